"""Schedules shared over the cars a study compares, in rounds until no lap improves.

The cars of a study are the nodes of a graph whose edges join the cars compared with each
other (:func:`grid_neighbours`, :func:`nearest_neighbours`, or a sensitivity table's rows).
Each car starts on its own lap (its own schedule, :mod:`lapsim.studies.schedules`). In each
round every car is driven on the schedules that won, in the round before, at the neighbours
whose winner changed then (all of them in the first round) and that lap faster than it,
unless it has driven that schedule already or it is the same as one it has; a schedule that
is strictly faster becomes the car's winner. The rounds end when no lap improved.

Then, of two neighbours, the slower has been driven on the faster's final winning schedule.
If the slower were the more capable car it would lap that schedule no slower than the faster
car does (the lap on a fixed schedule is monotone in capability): so the more capable of two
neighbours is never the slower (to the lap simulation's rounding, 1 ms). A faster car need
not be driven on a slower neighbour's schedule for this, and is not: measured on 2-axis
grids of 100 and 1025 points (Monza and Norisring, the STI, ``benchmarks/bench_sweep.py``),
that keeps a sweep to about 3.5 laps a point where driving every neighbour's winner
(``mode="all"``) takes 11 to 17 laps a point (its waves of ever better schedules cross the
grid one step a round), for laps faster by 12 to 24 ms on average.

A round is Jacobi-like: its work is fixed by the round before, so its outcome does not depend
on the order in which its laps end (threads, a Dask cluster), and a study stopped between two
rounds continues from the winners and the changes of the last whole round to the same end.
A winning schedule is always some car's own: the winners are kept as the index of that car.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from lapsim.studies.schedules import Drive, Schedule

#: Rounds at most (each round improves at least one lap, so they end well before this).
MAX_ROUNDS = 200
#: Which neighbours' schedules a car is driven on (:class:`Sharing`'s ``mode``): those of the
#: neighbours that lap faster than it (the default), or of every neighbour.
FASTER, ALL = "faster", "all"
MODES = (FASTER, ALL)
#: What a study's ``schedules`` option takes: a mode, or each car on its own schedule only.
CHOICES = (FASTER, ALL, "own")


def check_mode(schedules: str) -> None:
    """``schedules`` is one of :data:`CHOICES`; else a ConfigError saying what is."""
    if schedules not in CHOICES:
        from lapsim.errors import ConfigError

        raise ConfigError(f"schedules {schedules!r}: expected one of {', '.join(CHOICES)}")


class Work(NamedTuple):
    """What a round asks of one car: the cars whose own schedules it is to be driven on."""

    node: int
    origins: tuple[int, ...]


class Found(NamedTuple):
    """What a round found for one car: its fastest lap on the schedules of :class:`Work`
    (origin -1 and no drive where none was faster than its winner)."""

    node: int
    origin: int
    drive: Drive | None
    laps: int
    refused: int


def try_origins(laps, car, work: Work, schedules, best: float) -> Found:
    """Drive ``car`` on the schedules of ``work.origins`` (in order; ``schedules[k]`` is car
    ``k``'s); the first strictly fastest below ``best`` [s] wins."""
    origin, found, refused = -1, None, 0
    for k in work.origins:
        schedule = schedules[k]
        assert schedule is not None
        d = laps.on(car, schedule)
        if d is None:
            refused += 1
        elif d.lap_time < best:
            origin, found, best = k, d, d.lap_time
    return Found(work.node, origin, found, len(work.origins), refused)


class Sharing:
    """The state of the rounds: each car's winning schedule (the index of the car whose own
    it is) and lap, and which changed in the last round.

    Parameters
    ----------
    schedules : sequence of Schedule or None
        Each car's own schedule (None for a car without a lap: a failed point).
    drives : sequence of Drive or None
        Each car's best lap so far (its own at the start).
    neighbours : sequence of sequence of int
        The cars each car is compared with (made symmetric here).
    winners : sequence of int, optional
        Each car's winner so far (default: its own), for a study taken up again.
    changed : collection of int, optional
        The cars whose winner changed in the last round (default: all, as before round 1).
    rounds : int
        Rounds run so far.
    mode : {"faster", "all"}
        ``"faster"`` (default): a car is driven on a neighbour's schedule when that neighbour
        laps faster than it; ``"all"``: on every neighbour's. See the module's text.
    """

    def __init__(
        self,
        schedules: Sequence[Schedule | None],
        drives: Sequence[Drive | None],
        neighbours: Sequence[Sequence[int]],
        winners: Sequence[int] | None = None,
        changed: Sequence[int] | None = None,
        rounds: int = 0,
        mode: str = FASTER,
    ):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.mode = mode
        n = len(schedules)
        self.schedules = list(schedules)
        self.drives = list(drives)
        self.alive = [
            s is not None and d is not None for s, d in zip(schedules, drives, strict=True)
        ]
        links: list[set[int]] = [set() for _ in range(n)]
        for i, near in enumerate(neighbours):
            for j in near:
                if j != i and self.alive[i] and self.alive[j]:
                    links[i].add(int(j))
                    links[int(j)].add(i)
        self.neighbours = [sorted(s) for s in links]
        self.canon = _canonical(self.schedules)
        self.winners = [i if self.alive[i] else -1 for i in range(n)]
        if winners is not None:
            self.winners = [int(w) if self.alive[i] else -1 for i, w in enumerate(winners)]
        self.changed = set(range(n) if changed is None else (int(i) for i in changed))
        self.rounds = rounds
        self.tried: list[set[int]] = [{self.canon[i]} if self.alive[i] else set() for i in range(n)]
        self.laps = 0  # laps run by the rounds (the own laps not counted)
        self.refused = 0

    def work(self) -> list[Work]:
        """The next round's work: per car, the new winners of its neighbours it has not
        driven (none when the rounds are over)."""
        if self.rounds >= MAX_ROUNDS:
            return []
        out = []
        for i, near in enumerate(self.neighbours):
            if not self.alive[i]:
                continue
            mine = self.canon[self.winners[i]]
            mine_time = self.best(i)
            origins = sorted(
                {
                    self.canon[self.winners[j]]
                    for j in near
                    if j in self.changed and (self.mode == ALL or self.best(j) < mine_time)
                }
                - self.tried[i]
                - {mine}
            )
            if origins:
                out.append(Work(i, tuple(origins)))
        return out

    def apply(self, work: Sequence[Work], found: Sequence[Found]) -> list[int]:
        """Take in a whole round's results; returns the cars whose winner changed."""
        by_node = {f.node: f for f in found}
        changed = []
        for w in work:
            f = by_node[w.node]
            self.tried[w.node].update(w.origins)
            self.laps += f.laps
            self.refused += f.refused
            if f.origin >= 0 and f.drive is not None:
                self.winners[w.node] = f.origin
                self.drives[w.node] = f.drive
                changed.append(w.node)
        self.changed = set(changed)
        self.rounds += 1
        return changed

    def drive(self, node: int) -> Drive:
        """The fastest lap of a car that has one."""
        d = self.drives[node]
        if d is None:
            raise ValueError(f"car {node} has no lap")
        return d

    def best(self, node: int) -> float:
        d = self.drives[node]
        return d.lap_time if d is not None else math.inf


def _canonical(schedules: Sequence[Schedule | None]) -> list[int]:
    """For each schedule, the first one driving the same (equal gears on the same line)."""
    first: dict[tuple[int, bytes], int] = {}
    out = []
    for i, s in enumerate(schedules):
        if s is None:
            out.append(-1)
            continue
        key = (id(s.path), np.asarray(s.gears, dtype=np.int8).tobytes())
        out.append(first.setdefault(key, i))
    return out


def grid_neighbours(shape: Sequence[int]) -> list[list[int]]:
    """The neighbours of each point of a grid (C order, as :func:`lapsim.studies.sweep.plan`
    makes it): one step either way along each axis."""
    n = int(np.prod(shape))
    index = np.arange(n).reshape(tuple(shape))
    out: list[list[int]] = [[] for _ in range(n)]
    for axis in range(len(shape)):
        a = np.moveaxis(index, axis, 0)
        for lo, hi in zip(a[:-1].ravel(), a[1:].ravel(), strict=True):
            out[int(lo)].append(int(hi))
            out[int(hi)].append(int(lo))
    return out


def nearest_neighbours(points: np.ndarray, count: int) -> list[list[int]]:
    """The ``count`` nearest points of each point (in coordinates scaled to the points'
    range on each axis); with :class:`Sharing` the relation is made symmetric."""
    from scipy.spatial import cKDTree

    x = np.asarray(points, dtype=float)
    if len(x) < 2:
        return [[] for _ in range(len(x))]
    span = np.ptp(x, axis=0)
    scaled = (x - x.min(axis=0)) / np.where(span > 0.0, span, 1.0)
    k = min(count + 1, len(x))
    _, idx = cKDTree(scaled).query(scaled, k=k)
    return [[int(j) for j in row if j != i][:count] for i, row in enumerate(np.atleast_2d(idx))]


__all__ = [
    "ALL",
    "CHOICES",
    "FASTER",
    "MAX_ROUNDS",
    "MODES",
    "Found",
    "Sharing",
    "Work",
    "check_mode",
    "grid_neighbours",
    "nearest_neighbours",
    "try_origins",
]
