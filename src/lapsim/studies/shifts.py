"""Shift points moved for lap time: the design report's local search over the gear schedule.

The search starts from the gears the driver model chose (:func:`lapsim.simulate.driving.
choose_gear`) and takes the shifts in driving order: each is moved one point earlier and,
while the lap gets faster, further; if earlier does not pay, later. A sweep over every shift
is repeated until one gains nothing (or :data:`MAX_SWEEPS`). Every candidate is a whole lap
simulated with the schedule (:func:`lapsim.simulate.lap.simulate_lap` with ``gears``), so a
move is kept only for what it gains over the lap, shift time and throttle lag included.

A shift is where the scheduled gear changes from one point to the next; it keeps at least one
point between it and its neighbours, so shifts keep their order and none vanishes. The table
gives, per shift, where it was and where it is, the gears, the points moved and the time the
moves of that shift gained. A move the car cannot drive (a down-shift moved to where the lower
gear would take the engine past its rev limit: :func:`lapsim.studies.schedules.drive`) is not
taken.

The study's baseline, what the time gained is measured against, is the lap on the driver
model's gears (``gears="driver"``, the default) or on the least-time schedule of the exact
dynamic programme (``gears="optimal"``, the command line's ``--gears optimal``). The
``"global"`` search starts from that exact schedule either way (``"both"``, the default, runs
it), so the study's answer is never slower than the least-time schedule.

The laps drive the study's one line, by default the minimum-curvature line of the car as it is
(:mod:`lapsim.studies.line`). The study compares schedules of one car, so there are no other
cars' schedules to share: its candidates are schedules already.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
    from lapsim.studies.line import StudyLine
    from lapsim.track.path import Path
    from lapsim.vehicle.config import Vehicle

#: Sweeps over all shifts at most.
MAX_SWEEPS = 5
#: A move must gain more than this to be kept (rounding noise of a lap time). [s]
MIN_GAIN = 1e-9


@dataclass(frozen=True)
class Shift:
    """One shift of the schedule, before and after the search (``start_*``: in the schedule
    the search began from)."""

    number: int  # 1, 2, ... in driving order
    from_gear: int  # 1 = first
    to_gear: int
    start_index: int  # point where it began in the first-guess schedule
    index: int  # point where it begins now
    start_location: float  # [m]
    location: float  # [m]
    steps_moved: int  # points, negative = earlier
    time_gained: float  # [s] by the moves of this shift (> 0 is faster)


@dataclass
class ShiftResult:
    """The shift-point search: the schedule found, its lap, the first guess, every lap run."""

    lap: LapResult
    baseline: LapResult
    gears: np.ndarray  # the schedule found, one gear per point (1 = first)
    shifts: list[Shift]
    sweeps: int
    status: str  # "converged" (a sweep gained nothing), "max_sweeps" or "interrupted"
    method: str  # "local" (from the driver model's gears) or "global" (from the programme's)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    candidates: dict[str, float] = field(default_factory=dict)  # [s] lap time per search
    seed_lap_time: float = float("nan")  # [s] the lap on the schedule the search began from
    line: StudyLine | None = None  # the line every lap drove
    baseline_gears: str = "driver"  # the baseline's schedule: "driver" or "optimal"

    @property
    def time_gained(self) -> float:
        """[s] baseline lap time less the lap time found."""
        return self.baseline.lap_time - self.lap.lap_time

    def table(self) -> dict[str, list[Any]]:
        """The columns of ``shifts.csv``."""
        return {
            "shift": [s.number for s in self.shifts],
            "location_m": [s.location for s in self.shifts],
            "from_gear": [s.from_gear for s in self.shifts],
            "to_gear": [s.to_gear for s in self.shifts],
            "steps_moved": [s.steps_moved for s in self.shifts],
            "moved_m": [s.location - s.start_location for s in self.shifts],
            "first_guess_location_m": [s.start_location for s in self.shifts],
            "time_gained_s": [s.time_gained for s in self.shifts],
        }


def shift_indices(gears: np.ndarray, closed: bool) -> np.ndarray:
    """Points where the gear differs from the point before (on a closed lap, point 0 against
    the last point too)."""
    idx = np.flatnonzero(np.diff(gears)) + 1
    if closed and gears[0] != gears[-1]:
        idx = np.concatenate([[0], idx])
    return idx


#: The searches of :func:`optimize_shifts`.
METHODS = ("local", "global", "both")


def optimize_shifts(
    where: Any,
    vehicle: Vehicle,
    *,
    method: str = "both",
    line: Any = None,
    line_label: str | None = None,
    step: int = 1,
    max_sweeps: int = MAX_SWEEPS,
    progress: Callable[[dict[str, Any]], None] | None = None,
    stop: Callable[[], bool] | None = None,
    gears: str = "driver",
) -> ShiftResult:
    """The shift points for the least lap time.

    ``method``: ``"local"``, the report's search from the driver model's gears (see the
    module's text); ``"global"``, the same search from the least-time schedule of the exact
    dynamic programme (:func:`global_schedule`), which it can improve only where that
    schedule had to keep the driver's hold rule (the search does not check it);
    ``"both"`` (default) runs the two and keeps the faster, so the answer is never worse than
    the local search. ``ShiftResult.candidates`` has the lap time
    of each. ``gears``: the baseline the time gained is measured against, the lap on the
    driver model's gears (``"driver"``) or on the exact least-time schedule (``"optimal"``).
    """
    from lapsim.errors import SimulationError
    from lapsim.simulate.lap import simulate_lap

    if method not in METHODS:
        raise SimulationError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    from lapsim.studies.schedules import check_gears, course

    check_gears(gears)
    laps = course(where, vehicle, line, line_label=line_label)
    assert laps.line is not None
    where, line, line_label = laps.line.path, None, None  # the line resolved once
    exact = None  # the least-time schedule, computed once: the baseline's or the seed's
    if gears == "optimal" or method in ("global", "both"):
        exact = global_schedule(where, vehicle)
    driven = simulate_lap(where, vehicle, name=laps.name)  # the driver model's gears
    baseline = driven
    if gears == "optimal":
        baseline = simulate_lap(where, vehicle, name=laps.name, gears=exact)
    found: list[ShiftResult] = []
    if method in ("local", "both"):
        found.append(
            _search(
                where,
                vehicle,
                baseline,
                driven.gear,
                "local",
                line,
                line_label,
                step,
                max_sweeps,
                progress,
                stop,
            )
        )
    if method in ("global", "both") and not (found and found[0].status == "interrupted"):
        assert exact is not None
        found.append(
            _search(
                where,
                vehicle,
                baseline,
                exact,
                "global",
                line,
                line_label,
                step,
                max_sweeps,
                progress,
                stop,
            )
        )
    best = min(found, key=lambda r: r.lap.lap_time)
    best.candidates = {r.method: r.lap.lap_time for r in found}
    best.line = laps.line
    best.baseline_gears = gears
    for r in found:
        if r is not best:
            best.evaluations.extend(r.evaluations)
    return best


def _search(
    where: Any,
    vehicle: Vehicle,
    baseline: LapResult,
    seed: np.ndarray,
    method: str,
    line: Any,
    line_label: str | None,
    step: int,
    max_sweeps: int,
    progress: Callable[[dict[str, Any]], None] | None,
    stop: Callable[[], bool] | None,
) -> ShiftResult:
    """The local search from the schedule ``seed`` (1 = first, one per point).

    Parameters
    ----------
    where, line, line_label
        As :func:`lapsim.simulate.lap.simulate_lap` takes them.
    step : int
        Points per move (the line's step in metres each).
    progress : callable, optional
        Called after each shift with ``sweep``, ``shift``, ``lap_time``.
    stop : callable, optional
        Asked between shifts: ``True`` ends the search with status "interrupted" (the best
        schedule so far is kept).
    """
    from lapsim.errors import SimulationError
    from lapsim.simulate.lap import simulate_lap

    if isinstance(step, bool) or not isinstance(step, int) or step < 1:
        raise SimulationError(f"step must be a whole number of points >= 1, got {step!r}")
    if isinstance(max_sweeps, bool) or not isinstance(max_sweeps, int) or max_sweeps < 1:
        raise SimulationError(f"max_sweeps must be a whole number >= 1, got {max_sweeps!r}")
    closed = baseline.closed
    n = baseline.gear.shape[0]
    gears = np.asarray(seed, dtype=np.int64).copy()
    path = _path_of(where, line, line_label)

    def lap_time(schedule: np.ndarray) -> float:
        return _lap_time(path, vehicle, schedule)

    best = lap_time(gears)
    evaluations: list[dict[str, Any]] = [
        {"method": method, "sweep": 0, "shift": 0, "move": 0, "lap_time_s": best, "kept": True}
    ]
    start = shift_indices(gears, closed)
    current = start.copy()
    moved = np.zeros(len(start), dtype=np.int64)
    gained = np.zeros(len(start))
    status = "max_sweeps"
    sweeps = 0
    for sweep in range(1, max_sweeps + 1):
        sweeps = sweep
        sweep_gain = 0.0
        for k in range(len(current)):
            if stop is not None and stop():
                status = "interrupted"
                break
            for direction in (-1, 1):
                went = 0
                while True:
                    trial = _moved(gears, current, k, direction * step, closed)
                    if trial is None:
                        break
                    t = lap_time(trial)
                    kept = t < best - MIN_GAIN
                    evaluations.append(
                        {
                            "method": method,
                            "sweep": sweep,
                            "shift": k + 1,
                            "move": direction * step,
                            "lap_time_s": t,
                            "kept": kept,
                        }
                    )
                    if not kept:
                        break
                    gained[k] += best - t
                    sweep_gain += best - t
                    best = t
                    gears = trial
                    current[k] = (current[k] + direction * step) % n
                    moved[k] += direction * step
                    went += 1
                if went:
                    break  # it moved this way: no need to try the other
            if progress is not None:
                progress({"method": method, "sweep": sweep, "shift": k + 1, "lap_time": best})
        if status == "interrupted":
            break
        if sweep_gain <= 0.0:
            status = "converged"
            break
    lap = simulate_lap(
        where, vehicle, line=line, line_label=line_label, gears=gears, name=baseline.track
    )
    s = baseline.distance
    first = np.asarray(seed, dtype=np.int64)
    shifts = [
        Shift(
            number=k + 1,
            from_gear=int(first[(start[k] - 1) % n]),
            to_gear=int(first[start[k]]),
            start_index=int(start[k]),
            index=int(current[k]),
            start_location=float(s[start[k]]),
            location=float(s[current[k]]),
            steps_moved=int(moved[k]),
            time_gained=float(gained[k]),
        )
        for k in range(len(start))
    ]
    if not np.isclose(lap.lap_time, best, rtol=0.0, atol=1e-9):
        raise SimulationError(
            f"internal: the schedule found laps in {lap.lap_time:.9f} s, its search said "
            f"{best:.9f} s"
        )
    return ShiftResult(
        lap,
        baseline,
        gears,
        shifts,
        sweeps,
        status,
        method,
        evaluations,
        seed_lap_time=float(evaluations[0]["lap_time_s"]),
    )


def _moved(
    gears: np.ndarray, current: np.ndarray, k: int, by: int, closed: bool
) -> np.ndarray | None:
    """The schedule with shift ``k`` moved ``by`` points (negative: earlier), or None where
    that would reach a neighbouring shift or the end of an open course."""
    n = gears.shape[0]
    m = len(current)
    i = int(current[k])
    target = i + by
    if closed:
        prev = int(current[k - 1]) if m > 1 else i - n
        nxt = int(current[(k + 1) % m]) if m > 1 else i + n
        # distances along the lap, so that a wrap at the line is handled
        if by < 0 and (i - prev) % n <= -by:
            return None
        if by > 0 and (nxt - i) % n <= by:
            return None
    else:
        prev = int(current[k - 1]) if k > 0 else 0
        nxt = int(current[k + 1]) if k + 1 < m else n
        if target <= prev or target >= nxt or target < 1:
            return None
    trial = gears.copy()
    old, new = gears[(i - 1) % n], gears[i]
    if by < 0:
        for j in range(target, i):
            trial[j % n] = new
    else:
        for j in range(i, target):
            trial[j % n] = old
    return trial


def _path_of(where: Any, line: Any, line_label: str | None) -> Path:
    from lapsim.simulate.lap import _resolve_path

    return _resolve_path(where, line, line_label)[0]


def _lap_time(path: Path, vehicle: Vehicle, schedule: np.ndarray) -> float:
    """The lap time of ``path`` with the gear ``schedule`` (1 = first), straight from the
    kernel (no result table built); infinite where the car cannot drive it."""
    from lapsim.studies.schedules import drive

    found = drive(path, vehicle, np.asarray(schedule))
    return math.inf if found is None else found.lap_time


def global_schedule(where: Any, vehicle: Vehicle, *, line: Any = None, line_label=None):
    """The least-time gear schedule (1 = first, one per point) of the exact dynamic programme
    (:func:`lapsim.simulate.gears.least_time_schedule`), from the same start as the lap
    simulation."""
    from lapsim.simulate.gears import least_time_schedule

    return least_time_schedule(_path_of(where, line, line_label), vehicle).gears


def heuristic_schedule(where: Any, vehicle: Vehicle, *, line: Any = None, line_label=None):
    """A quick gear schedule (1 = first, one per point): the two-label heuristic programme of
    :mod:`lapsim.simulate.two_label`, from the same start as the lap simulation (the gearing
    study's per-candidate schedule)."""
    from lapsim.simulate import braking, driving, two_label
    from lapsim.simulate.lap import kernel_arrays, packed

    path = _path_of(where, line, line_label)
    car = packed(vehicle)
    p, tab = car.params, car.table
    curvature, seg = kernel_arrays(path)
    closed = bool(path.closed)
    bound = braking.speed_bound(p, tab, curvature)
    back = braking.backward_pass(p, tab, curvature, seg, bound, closed)
    start = int(np.argmin(back)) if closed else 0
    state = driving.start_state(p, tab, back[start] if closed else 0.0)
    schedule, _ = two_label.optimal_schedule(
        p,
        tab,
        curvature,
        seg,
        back,
        closed,
        start,
        state.speed,
        state.gear,
        state.torque,
        state.dt_prev,
    )
    return schedule + 1
