"""The rounds of a sweep that share the points' gear schedules (:mod:`lapsim.studies.sharing`).

Once every point has its lap on its own schedule (a row of the sweep, which keeps that
schedule), each point is driven on the winning schedules of its neighbours: along each axis
of a grid the point one step either way, in a Latin hypercube its nearest points
(:data:`NEAREST_PER_AXIS` per axis), round after round until no lap improves. A round's laps
run on the study engine like the points (local threads or a Dask cluster); the rows are
brought up to date after each whole round, with the schedule that won (``schedule``: ``own``
or ``point N``) and the lap's figures, and the rounds' progress is what a resumed sweep takes
up (:func:`record`, :func:`restore`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.studies.schedules import OWN, Drive, Schedule, decode
from lapsim.studies.sharing import Found, Sharing, Work, try_origins

if TYPE_CHECKING:
    from lapsim.studies.sweep import PointTask

#: Nearest points a point of a Latin hypercube is compared with, per axis.
NEAREST_PER_AXIS = 2


@dataclass(frozen=True, eq=False)
class ShareTask:
    """One round as a task of :func:`lapsim.studies.engine.run_tasks`: ``task(k)`` drives the
    car of ``work[k]`` on the schedules it names. Picklable."""

    point: PointTask
    work: tuple[Work, ...]
    schedules: Mapping[int, Schedule]  # the schedules the work names, by the car they are of
    best: tuple[float, ...]  # [s] each work item's car's best lap so far

    def __call__(self, k: int) -> Found:
        w = self.work[k]
        car, pv = self.point.car(w.node), self.point.packed(w.node)
        return try_origins(self.point.laps, car, w, self.schedules, self.best[k], pv)


def neighbours(design: str, axes: Sequence[Any], points: Sequence[Sequence[float]]):
    """The points each point is compared with: grid neighbours, or nearest points."""
    from lapsim.studies.sharing import grid_neighbours, nearest_neighbours

    shape = [len(a.values) for a in axes]
    if design == "grid" and int(np.prod(shape)) == len(points):
        return grid_neighbours(shape)
    return nearest_neighbours(np.asarray(points, dtype=float), NEAREST_PER_AXIS * len(axes))


def _schedule(task: PointTask, row: dict[str, Any] | None) -> Schedule | None:
    """A row's own schedule (and, with lines re-optimized for each point, its line)."""
    if row is None or row["status"] != "ok":
        return None
    origin = f"point {row['point']}"
    lam = row.get("lambda")
    if lam is not None:
        lam = np.asarray(lam, dtype=float)
        path = task.laps.where.line(lam)
        return Schedule(decode(row["gears"], path.x.shape[0]), origin, path, lam)
    assert task.laps.line is not None
    return Schedule(decode(row["gears"], task.laps.line.path.x.shape[0]), origin)


def _drive(row: dict[str, Any] | None) -> Drive | None:
    if row is None or row["status"] != "ok":
        return None
    return Drive(row["lap_time_s"], row["top_speed_mps"], row["min_speed_mps"], row["gear_changes"])


def _winner(index: int, row: dict[str, Any] | None) -> int:
    if row is None or row["status"] != "ok" or row["schedule"] == OWN:
        return index
    return int(str(row["schedule"]).split()[-1]) - 1


def record(state: Sharing) -> dict[str, Any]:
    """The rounds' progress, as a sweep's state keeps it."""
    return {
        "rounds": state.rounds,
        "pending": sorted(state.pending),
        "complete": not state.pending,
        "laps": state.laps,
        "refused": state.refused,
    }


def restore(task: PointTask, rows, graph, saved: dict[str, Any] | None, mode: str) -> Sharing:
    """The rounds' state from the rows (their winners and laps) and the saved progress."""
    state = Sharing(
        [_schedule(task, r) for r in rows],
        [_drive(r) for r in rows],
        graph,
        winners=[_winner(i, r) for i, r in enumerate(rows)],
        pending=None if saved is None else saved["pending"],
        rounds=0 if saved is None else int(saved["rounds"]),
        mode=mode,
    )
    if saved is not None:
        state.laps, state.refused = int(saved["laps"]), int(saved["refused"])
    return state


def share_rounds(
    task: PointTask,
    rows: list[dict[str, Any] | None],
    graph: list[list[int]],
    saved: dict[str, Any] | None,
    *,
    workers: int | None,
    scheduler: str | None,
    progress: Callable[[int, int], None] | None,
    stop: Callable[[], bool] | None,
    on_round: Callable[[dict[str, Any], dict[int, dict[str, Any]]], None] | None,
    mode: str,
) -> tuple[str, str, dict[str, Any]]:
    """Run the rounds from where ``saved`` left them, updating ``rows`` in place after each
    whole round (``on_round(info, {index: row})`` then, with the rounds' progress as
    :func:`record` gives it). Returns ``(status, message, info)``: "complete", or
    "interrupted" (a stop request, or the engine could not finish: the message says why)
    with the rows as of the last whole round."""
    from lapsim.studies.engine import EngineError, run_tasks

    state = restore(task, rows, graph, saved, mode)
    while state.pending:
        if stop is not None and stop():
            return "interrupted", "", record(state)
        done = state.next_round()
        if done.work:
            needed: dict[int, Schedule] = {}
            for w in done.work:
                for k in w.origins:
                    schedule = state.schedules[k]
                    assert schedule is not None  # a car without a lap has no neighbours
                    needed[k] = schedule
            best = tuple(state.best(w.node) for w in done.work)
            job = ShareTask(task, tuple(done.work), needed, best)
            try:
                found, status = run_tasks(
                    job,
                    len(done.work),
                    workers=workers,
                    scheduler=scheduler,
                    progress=progress,
                    stop=stop,
                )
            except EngineError as exc:
                return "interrupted", str(exc), record(state)
            if status != "complete":
                return "interrupted", "", record(state)
        else:
            found = []
        changed = state.apply(done, [f for f in found if f is not None])
        updated: dict[int, dict[str, Any]] = {}
        for node in changed:
            row = rows[node]
            d = state.drives[node]
            assert row is not None and d is not None
            row.update(
                lap_time_s=d.lap_time,
                schedule=f"point {state.winners[node] + 1}",
                top_speed_mps=d.top_speed,
                min_speed_mps=d.min_speed,
                gear_changes=d.gear_changes,
            )
            updated[node] = row
        if on_round is not None and done.work:
            on_round(record(state), updated)
    return "complete", "", record(state)


__all__ = ["NEAREST_PER_AXIS", "ShareTask", "neighbours", "record", "restore", "share_rounds"]
