"""Gear ratios and final drive for a track: the lap time over bounded ratios.

The lap time as a function of the gearing is not smooth: a gear change that appears or
vanishes makes it jump, so the search uses no derivatives.

- **Final drive only** (default): a scan of :data:`SCAN_POINTS` values over the bounds, then a
  golden-section refinement between the neighbours of the best one. The scan is what finds
  the right basin among the jumps; the refinement is what makes the answer precise.
- **Every ratio** (``ratios=True``): the final drive as above, then a pattern search in the
  logarithms of the gear ratios and the final drive from there, each move a factor
  (``exp(+-step)``) on one ratio; the step halves when no move pays, down to
  :data:`MIN_STEP`.

Every candidate respects: the bounds (a factor of the car's own value each way), gear ratios
strictly falling from first to top by at least :data:`MIN_RATIO_GAP`, and, with
``min_top_speed``, the road speed at the rev limit in top gear. The rev limit itself is always
respected (the lap simulation holds the engine at it). The lap of each candidate is driven on
its own schedule as ``gears`` says: ``"heuristic"`` (the default), the two-label heuristic
schedule (:func:`lapsim.studies.shifts.heuristic_schedule`, about eight laps' time per
candidate); ``"optimal"``, its least-time schedule of the exact dynamic programme
(:func:`lapsim.simulate.gears.least_time_schedule`, the command line's ``--gears optimal``:
exact, and slower per candidate today); or ``"driver"``, the driver model's gears. The
driver model's gears reward a gearing for needing fewer of its poorly placed shifts: on
Monza with the STI they ask for a final drive 28 % shorter, worth 1.4 s, where on the
heuristic schedule the same change is worth 0.09 s.

Every lap drives the study's one line (default the minimum-curvature line of the car as it is,
:mod:`lapsim.studies.line`), and a candidate's lap is the fastest on its own schedule (as
``schedule`` says) and on the schedule of the car as it is (:class:`lapsim.studies.schedules.
Against`): a gearing is never judged on a schedule worse than one it can drive.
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
    from lapsim.vehicle.config import Vehicle

#: Final drives scanned before the refinement.
SCAN_POINTS = 25
#: Golden-section steps of the refinement.
REFINE_STEPS = 20
#: First step of the pattern search, as a log-factor (4 %). [-]
FIRST_STEP = 0.04
#: The pattern search stops below this step (0.25 %). [-]
MIN_STEP = 0.0025
#: Each gear at least this share shorter than the one below it. [-]
MIN_RATIO_GAP = 0.01
#: The own schedules a candidate's lap is driven on (``--gears``): the driver model's, the
#: two-label heuristic's, the exact programme's.
GEARS = ("driver", "heuristic", "optimal")
#: The default of :data:`GEARS` (the exact programme is the slower per candidate).
DEFAULT_GEARS = "heuristic"


@dataclass
class GearingResult:
    """The gearing found, its lap, the car's own, and every candidate tried."""

    vehicle: Vehicle  # the car with the gearing found
    lap: LapResult
    baseline: LapResult
    final_drive: float  # [-]
    gear_ratios: tuple[float, ...]  # [-]
    status: str  # "converged" or "interrupted"
    baseline_final_drive: float  # [-] the car's own
    baseline_gear_ratios: tuple[float, ...]  # [-] the car's own
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    line: StudyLine | None = None  # the line every lap drove
    schedule: str = "own"  # whose gear schedule ``lap`` is on ("own", the car as it is)
    gears: str = DEFAULT_GEARS  # each candidate's own schedule (GEARS)

    @property
    def time_gained(self) -> float:
        """[s] the car's own lap time less the one found."""
        return self.baseline.lap_time - self.lap.lap_time


def optimize_gearing(
    where: Any,
    vehicle: Vehicle,
    *,
    ratios: bool = False,
    bounds: float = 0.3,
    min_top_speed: float | None = None,
    gears: str = DEFAULT_GEARS,
    line: Any = None,
    line_label: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    stop: Callable[[], bool] | None = None,
    schedules: str = "faster",
) -> GearingResult:
    """The gearing of ``vehicle`` for the least lap time on ``where`` (see the module's text).

    Parameters
    ----------
    ratios : bool
        Every gear ratio and the final drive (else the final drive alone).
    bounds : float
        Each ratio stays within a factor ``1 +- bounds`` of the car's own. [-]
    min_top_speed : float, optional
        The road speed at the rev limit in top gear must stay at least this. [m/s]
    gears : {"heuristic", "optimal", "driver"}
        Each candidate's own gear schedule (see the module's text).
    stop : callable, optional
        Asked between candidates: ``True`` ends the search ("interrupted"; the best so far is
        kept).
    schedules : {"faster", "all", "own"}
        How a candidate shares the schedule of the car as it is
        (:func:`lapsim.studies.schedules.fastest`).
    """
    from lapsim.errors import ConfigError
    from lapsim.simulate.lap import simulate_lap
    from lapsim.studies.schedules import BASELINE, Against, Schedule, check_gears, course
    from lapsim.studies.sharing import check_mode

    if not (isinstance(bounds, (int, float)) and 0.0 < bounds < 0.9):
        raise ConfigError(f"bounds must be a share between 0 and 0.9, got {bounds!r}")
    own_gears = check_gears(gears, GEARS)  # ``gears`` below: a candidate's ratios
    if min_top_speed is not None and not (math.isfinite(min_top_speed) and min_top_speed > 0):
        raise ConfigError(f"min_top_speed must be a speed > 0 m/s, got {min_top_speed!r}")
    check_mode(schedules)
    base_fd = float(vehicle.transmission.final_drive)
    base_ratios = np.array(vehicle.transmission.gear_ratios, dtype=float)
    start_fd = base_fd
    if min_top_speed is not None and vehicle.top_speed < min_top_speed:
        # the car's own is too short: start from the final drive that just reaches it
        start_fd = base_fd * vehicle.top_speed / min_top_speed * (1.0 - 1e-9)
        if start_fd < base_fd * (1.0 - bounds):
            reach = _top_speed(vehicle, base_fd * (1.0 - bounds), base_ratios)
            raise ConfigError(
                f"{vehicle.name} reaches {vehicle.top_speed * 3.6:.1f} km/h at the rev limit "
                f"in top gear; within the bounds ({bounds:.0%}) the final drive gives at most "
                f"{reach * 3.6:.1f} km/h, below the minimum top speed "
                f"{min_top_speed * 3.6:.1f} km/h asked for"
            )
    evaluations: list[dict[str, Any]] = []
    cache: dict[tuple[float, ...], float] = {}
    laps = course(where, vehicle, line, line_label=line_label)
    assert laps.line is not None
    path = laps.line.path

    def own_of(car: Vehicle) -> LapResult:
        """The car's lap on its own schedule, as ``gears`` says."""
        if own_gears == "heuristic":
            from lapsim.studies.shifts import heuristic_schedule

            return simulate_lap(path, car, name=laps.name, gears=heuristic_schedule(path, car))
        return simulate_lap(path, car, name=laps.name, gears=own_gears)

    base_lap = own_of(vehicle)
    shared = Against(laps, Schedule.of(base_lap, BASELINE), schedules)

    def lap_of(car: Vehicle) -> tuple[LapResult, str]:
        if car is vehicle:
            return base_lap, "own"
        lap = own_of(car)
        return shared.lap(car, (lap, Schedule.of(lap, "own")))

    def evaluate(fd: float, gears: np.ndarray) -> float:
        key = (round(fd, 12), *np.round(gears, 12))
        if key in cache:
            return cache[key]
        top = _top_speed(vehicle, fd, gears)
        feasible = _feasible(top, fd, gears, base_fd, base_ratios, bounds, min_top_speed)
        t, won = math.inf, ""
        if feasible:
            lap, won = lap_of(_with_gearing(vehicle, fd, gears))
            t = lap.lap_time
        cache[key] = t
        evaluations.append(
            {
                "final_drive": fd,
                **{f"gear_{k + 1}": float(g) for k, g in enumerate(gears)},
                "top_speed_mps": top,
                "feasible": feasible,
                "lap_time_s": t,
                "schedule": won,
            }
        )
        if progress is not None:
            progress({"evaluations": len(evaluations), "lap_time": min(cache.values())})
        return t

    baseline = base_lap
    own_ok = min_top_speed is None or vehicle.top_speed >= min_top_speed
    cache[(round(base_fd, 12), *np.round(base_ratios, 12))] = (
        baseline.lap_time if own_ok else math.inf
    )
    status = "converged"
    fd, status = _scan_and_refine(evaluate, base_fd, base_ratios, bounds, stop)
    found_ratios = base_ratios
    if ratios and status != "interrupted":
        if not math.isfinite(evaluate(fd, found_ratios)):
            fd = start_fd
        fd, found_ratios, status = _pattern_search(evaluate, fd, base_ratios, stop)
    if not math.isfinite(min(cache.values())):
        raise ConfigError(
            f"no gearing within the bounds ({bounds:.0%}) meets the minimum top speed"
        )
    best = _with_gearing(vehicle, fd, found_ratios)
    lap, won = lap_of(best)
    if own_ok and lap.lap_time > baseline.lap_time:  # the car's own was never beaten
        best, lap, fd, found_ratios, won = vehicle, baseline, base_fd, base_ratios, "own"
    return GearingResult(
        best,
        lap,
        baseline,
        fd,
        tuple(float(g) for g in found_ratios),
        status,
        base_fd,
        tuple(float(g) for g in base_ratios),
        evaluations,
        laps.line,
        won,
        own_gears,
    )


def _with_gearing(vehicle: Vehicle, fd: float, gears: np.ndarray) -> Vehicle:
    from lapsim.studies.parameters import editable
    from lapsim.vehicle.config import Vehicle

    data = editable(vehicle)
    data["transmission"]["final_drive"] = float(fd)
    data["transmission"]["gear_ratios"] = [float(g) for g in gears]
    return Vehicle.model_validate(data)


def _top_speed(vehicle: Vehicle, fd: float, gears: np.ndarray) -> float:
    """Road speed at the rev limit in top gear with this gearing. [m/s]"""
    overall = float(gears[-1]) * vehicle.transmission.primary_ratio * fd
    return vehicle.engine.rev_limit * vehicle.tire.radius / overall


def _feasible(top, fd, gears, base_fd, base_ratios, bounds, min_top_speed) -> bool:
    lo, hi = 1.0 - bounds, 1.0 + bounds
    if not lo * base_fd <= fd <= hi * base_fd:
        return False
    if np.any(gears < lo * base_ratios) or np.any(gears > hi * base_ratios):
        return False
    if np.any(gears[1:] > gears[:-1] * (1.0 - MIN_RATIO_GAP)):
        return False
    return min_top_speed is None or top >= min_top_speed


def _scan_and_refine(evaluate, base_fd, gears, bounds, stop) -> tuple[float, str]:
    grid = np.linspace(base_fd * (1.0 - bounds), base_fd * (1.0 + bounds), SCAN_POINTS)
    times = []
    for fd in grid:
        if stop is not None and stop():
            break
        times.append(evaluate(float(fd), gears))
    if len(times) < len(grid):
        done = grid[: len(times)]
        k = int(np.argmin(times)) if times else 0
        return (float(done[k]) if times else base_fd), "interrupted"
    k = int(np.argmin(times))
    a = float(grid[max(k - 1, 0)])
    b = float(grid[min(k + 1, len(grid) - 1)])
    best_fd, best_t = float(grid[k]), times[k]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fdd = evaluate(c, gears), evaluate(d, gears)
    for _ in range(REFINE_STEPS):
        if stop is not None and stop():
            return (best_fd, "interrupted")
        if fc <= fdd:
            b, d, fdd = d, c, fc
            c = b - ratio * (b - a)
            fc = evaluate(c, gears)
        else:
            a, c, fc = c, d, fdd
            d = a + ratio * (b - a)
            fdd = evaluate(d, gears)
        for x, fx in ((c, fc), (d, fdd)):
            if fx < best_t:
                best_fd, best_t = x, fx
    return best_fd, "converged"


def _pattern_search(evaluate, base_fd, base_ratios, stop) -> tuple[float, np.ndarray, str]:
    x = np.log(np.concatenate([[base_fd], base_ratios]))
    best = evaluate(base_fd, base_ratios)
    step = FIRST_STEP
    while step >= MIN_STEP:
        improved = False
        for k in range(x.shape[0]):
            for sign in (-1.0, 1.0):
                if stop is not None and stop():
                    return float(math.exp(x[0])), np.exp(x[1:]), "interrupted"
                trial = x.copy()
                trial[k] += sign * step
                t = evaluate(float(math.exp(trial[0])), np.exp(trial[1:]))
                if t < best - 1e-9:
                    x, best, improved = trial, t, True
                    break
        if not improved:
            step *= 0.5
    return float(math.exp(x[0])), np.exp(x[1:]), "converged"
