"""Spring rates for a track: the front and rear rates that keep the suspension off its bump
stops everywhere on the lap, with the least stiffness or the fastest lap.

Every evaluation is a whole lap of the car with the rates ``(k_f, k_r)`` (and the weight
distribution studied): the lap gives the wheel travel at every point
(:func:`lapsim.vehicle.suspension.lap_travel`), and the springs are feasible where the least
bump travel left over the lap, front and rear, is not negative. The springs change the lap as
well: their roll stiffness sets each axle's share of the lateral load transfer, and with
load-sensitive tyres the cornering limit.

For each weight distribution, in three parts:

1. **A grid** of :data:`GRID_POINTS` x :data:`GRID_POINTS` rate pairs (geometric steps) maps the
   feasible region (its boundary is the line of pairs that just touch the bump stops) and the
   lap time; the grid's best feasible pair is the fallback answer.
2. **From each starting guess**, a constrained search (COBYLA, :func:`scipy.optimize.minimize`,
   in coordinates scaled to the bounds) for the least ``k_f + k_r`` (``objective="stiffness"``)
   or the least lap time (``"lap-time"``) with both bump margins >= 0.
3. **The guesses must agree**: their pairs within :data:`AGREE_SHARE` of the bounds' span, or
   their objectives within :data:`AGREE_STIFFNESS` / :data:`AGREE_TIME`; otherwise the best
   feasible one is taken and the status says so. With ``"lap-time"``, a lap time that moves
   by less than :data:`FLAT_TOLERANCE` over the feasible grid is "flat": no pair is claimed.

The grid and the searches are tasks of :func:`lapsim.studies.engine.run_tasks`, on local
threads or a Dask cluster. The ride height is taken as set back to the same static position
for every rate and weight distribution, so the bump travel is the car's own. Every lap drives
the study's one line (default the minimum-curvature line of the car as it is) and is the
fastest on the car's own gear schedule and the schedule of the car as it is
(:class:`lapsim.studies.schedules.Against`); its wheel travel is that lap's.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.errors import ConfigError, LapsimError
from lapsim.units import format_quantity, from_si

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
    from lapsim.studies.line import StudyLine
    from lapsim.studies.schedules import Against
    from lapsim.vehicle.config import Vehicle

#: Rates per axis of the grid.
GRID_POINTS = 11
#: Default bounds: these factors of the car's own rate. [-]
BOUNDS_FACTOR = (0.25, 3.0)
#: The searches end within this share of the bounds' span. [-]
RATE_TOLERANCE = 1e-3
#: Most laps one search runs.
MAX_LAPS = 120
#: Pairs within this share of the span agree. [-]
AGREE_SHARE = 0.02
#: ... or stiffness sums within this share of the span of the sum. [-]
AGREE_STIFFNESS = 0.005
#: ... or lap times within this. [s]
AGREE_TIME = 1e-3
#: Feasible lap times of the grid closer than this make the lap flat in the springs. [s]
FLAT_TOLERANCE = 1e-3
#: The objectives.
OBJECTIVES = ("stiffness", "lap-time")

_FRONT, _REAR, _WEIGHT = (
    "suspension.spring_rate_front",
    "suspension.spring_rate_rear",
    "chassis.weight_dist_front",
)


def rate_fields(front: float, rear: float, digits: int | None = None) -> dict[str, float]:
    """Front and rear rates [N/m] as unit-suffixed fields (``spring_rate_front_lbf_per_in``,
    ... ``_n_per_mm``), rounded to ``digits`` decimals if given."""
    fields = {
        f"spring_rate_{axle}_{name}": from_si(value, unit)
        for unit, name in (("lbf/in", "lbf_per_in"), ("N/mm", "n_per_mm"))
        for axle, value in (("front", front), ("rear", rear))
    }
    return fields if digits is None else {k: round(v, digits) for k, v in fields.items()}


def rate(value: float) -> str:
    """A spring rate for people: ``220 lbf/in (38.5 N/mm)``."""
    return f"{from_si(value, 'lbf/in'):.1f} lbf/in ({from_si(value, 'N/mm'):.2f} N/mm)"


@dataclass
class Evaluation:
    """One lap: the rates, the weight distribution and what the lap gave."""

    weight_front: float  # [-]
    rate_front: float  # [N/m]
    rate_rear: float  # [N/m]
    source: str  # "grid", "guess k" or "own"
    lap_time: float = math.nan  # [s]
    schedule: str = ""  # whose gear schedule the lap is on ("own" or the car as it is)
    bump_left_front: float = math.nan  # least bump travel left over the lap [m]
    bump_left_rear: float = math.nan  # [m]
    message: str = ""  # why the lap failed ("" when it ran)

    @property
    def ran(self) -> bool:
        return not self.message

    @property
    def margin(self) -> float:
        """The smaller bump margin [m] (-inf for a failed lap)."""
        return min(self.bump_left_front, self.bump_left_rear) if self.ran else -math.inf

    @property
    def feasible(self) -> bool:
        return self.ran and self.margin >= 0.0

    def row(self) -> dict[str, Any]:
        return {
            "weight_dist_front": self.weight_front,
            "source": self.source,
            **rate_fields(self.rate_front, self.rate_rear),
            "lap_time_s": self.lap_time,
            "schedule": self.schedule,
            "bump_left_front_m": self.bump_left_front,
            "bump_left_rear_m": self.bump_left_rear,
            "feasible": self.feasible,
            "message": self.message,
        }


@dataclass
class GuessResult:
    """Where one starting guess's search ended."""

    guess: tuple[float, float]  # [N/m]
    found: Evaluation  # the best feasible pair it ran (its own end if none was feasible)
    laps: int
    success: bool  # ended feasible, converged
    message: str
    evaluations: list[Evaluation] = field(default_factory=list)  # every lap it ran


@dataclass
class WeightResult:
    """The study of one weight distribution."""

    weight_front: float
    own: Evaluation  # the car's own rates
    found: Evaluation | None  # None when infeasible within the bounds, or flat
    status: str  # "converged", "guesses disagree", "infeasible", "flat" or "interrupted"
    message: str
    guesses: list[GuessResult] = field(default_factory=list)
    grid: list[Evaluation] = field(default_factory=list)


@dataclass
class SpringsResult:
    """Every weight distribution studied, every lap run, and the first one's car and lap."""

    objective: str
    bounds: tuple[tuple[float, float], tuple[float, float]]  # [N/m] front, rear
    weights: list[WeightResult]
    vehicle: Vehicle  # the first weight distribution's car with its springs found (or own)
    lap: LapResult
    baseline: LapResult  # the car as it is
    status: str
    message: str
    line: StudyLine | None = None  # the line every lap drove
    schedule: str = "own"  # whose gear schedule ``lap`` is on ("own", the car as it is)
    gears: str = "driver"  # each car's own schedule: "driver" or "optimal"

    @functools.cached_property
    def evaluations(self) -> list[dict[str, Any]]:
        """Every lap run, as the rows of ``evaluations.csv``."""
        rows = []
        for w in self.weights:
            for e in [w.own, *w.grid, *(e for g in w.guesses for e in g.evaluations)]:
                rows.append(e.row())
        for k, r in enumerate(rows):
            r["evaluation"] = k + 1
        return rows


def _car(vehicle: Vehicle, weight: float, front: float, rear: float) -> Vehicle:
    from lapsim.studies.parameters import parameter, with_values

    return with_values(
        vehicle,
        [(parameter(_WEIGHT), weight), (parameter(_FRONT), front), (parameter(_REAR), rear)],
    )


def evaluate(shared: Against, vehicle, weight, front, rear, source):
    """One :class:`Evaluation`: the lap of ``vehicle`` at these rates [N/m] and weight."""
    e = Evaluation(weight, float(front), float(rear), source)
    try:
        lap, e.schedule = shared.lap(_car(vehicle, weight, front, rear))
        assert lap.suspension is not None
        e.bump_left_front, e.bump_left_rear = lap.suspension.margins()
        e.lap_time = float(lap.lap_time)
    except LapsimError as exc:
        e.message = str(exc).splitlines()[0]
    return e


def _search(shared, vehicle, weight, guess, objective, bounds, name):
    """A COBYLA search from ``guess`` (see the module's text): a :class:`GuessResult`."""
    from scipy.optimize import minimize

    lo = np.array([bounds[0][0], bounds[1][0]])
    span = np.array([bounds[0][1], bounds[1][1]]) - lo
    seen: dict[tuple[float, float], Evaluation] = {}

    def run(u) -> Evaluation:
        k = lo + np.clip(u, 0.0, 1.0) * span
        key = (round(float(k[0]), 6), round(float(k[1]), 6))
        if key not in seen:
            seen[key] = evaluate(shared, vehicle, weight, *key, name)
        return seen[key]

    def cost(u) -> float:
        if objective == "stiffness":
            return float(np.sum(lo + np.clip(u, 0.0, 1.0) * span) / np.sum(span))
        e = run(u)
        return e.lap_time if e.ran else 1e6

    def margin(u, axle: int) -> float:
        e = run(u)
        if not e.ran:
            return -1.0
        return (e.bump_left_front, e.bump_left_rear)[axle] / vehicle.suspension.bump_travel

    # COBYLA's linear models can stop short on the kinks of the bump margins (a maximum over
    # the lap's points): a second, smaller start from where the first ended polishes that
    x = (np.asarray(guess, dtype=float) - lo) / span
    for rho in (0.2, 0.05):
        res = minimize(
            cost,
            x,
            method="COBYLA",
            bounds=[(0.0, 1.0), (0.0, 1.0)],
            constraints=[
                {"type": "ineq", "fun": margin, "args": (0,)},
                {"type": "ineq", "fun": margin, "args": (1,)},
            ],
            options={"rhobeg": rho, "tol": RATE_TOLERANCE, "maxiter": MAX_LAPS // 2},
        )
        x = np.clip(res.x, 0.0, 1.0)
    end = run(x)
    feasible = [e for e in seen.values() if e.feasible]
    best = min(feasible, key=lambda e: _objective(e, objective)) if feasible else end
    ok = bool(res.success) and best.feasible
    start = (float(guess[0]), float(guess[1]))
    return GuessResult(start, best, len(seen), ok, str(res.message), list(seen.values()))


def _objective(e: Evaluation, objective: str) -> float:
    return e.rate_front + e.rate_rear if objective == "stiffness" else e.lap_time


def study_springs(
    track: Any,
    vehicle: Vehicle,
    *,
    weights: Sequence[float] | None = None,
    objective: str = "stiffness",
    bounds: tuple[tuple[float, float] | None, tuple[float, float] | None] | None = None,
    guesses: Sequence[tuple[float, float]] | None = None,
    grid_points: int = GRID_POINTS,
    line: Any = None,
    line_label: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
    schedules: str = "faster",
    gears: str = "driver",
) -> SpringsResult:
    """The spring rates of ``vehicle`` for ``track`` (see the module's text).

    Parameters
    ----------
    weights : sequence of float, optional
        Front weight shares to study, in (0, 1); default the car's own.
    objective : {"stiffness", "lap-time"}
        The least ``k_f + k_r`` or the fastest lap, off the bump stops.
    bounds : ((lo, hi) or None, (lo, hi) or None), optional
        Front and rear rates allowed [N/m]; for an axle not given, :data:`BOUNDS_FACTOR` of
        the car's own rate.
    guesses : sequence of (float, float), optional
        Starting pairs [N/m] inside the bounds; default the car's own and four pairs near the
        corners of the bounds.
    line, line_label :
        The line every lap drives (:func:`lapsim.studies.line.study_line`): default the
        minimum-curvature line of the car as it is.
    workers, scheduler :
        Where the laps run (:func:`lapsim.studies.engine.run_tasks`).
    progress : callable, optional
        ``progress(done, total)`` over the grid's laps and then the searches.
    stop : callable, optional
        ``True`` ends the study: the laps running end, the best so far is kept.
    schedules : {"faster", "all", "own"}
        How a lap shares the schedule of the car as it is
        (:func:`lapsim.studies.schedules.fastest`).
    gears : {"driver", "optimal"}
        Each car's own gear schedule (:func:`lapsim.studies.schedules.course`): the driver
        model's gears, or its least-time schedule.
    """
    from lapsim.studies.engine import run_tasks
    from lapsim.studies.schedules import against

    s = vehicle.suspension
    if s is None:
        raise ConfigError(
            f"{vehicle.name}: no [suspension] (springs, roll centres, travel), so the springs "
            "cannot be studied; give one in the car file"
        )
    if objective not in OBJECTIVES:
        raise ConfigError(f"objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    own = (float(s.spring_rate_front), float(s.spring_rate_rear))
    limits = _bounds(own, bounds)
    for (lo, hi), axle in zip(limits, ("front", "rear"), strict=True):
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise ConfigError(f"{axle} spring bounds {lo!r} to {hi!r}: expected 0 < LO < HI")
    if not 2 <= grid_points <= 101:
        raise ConfigError(f"grid points {grid_points}: expected 2 to 101")
    weights = [float(vehicle.chassis.weight_dist_front)] if not weights else list(weights)
    for w in weights:
        if not 0.05 <= w <= 0.95:
            raise ConfigError(f"weight distribution {w!r}: expected a front share of 0.05 to 0.95")
    starts = (
        _default_guesses(own, limits)
        if guesses is None
        else [(float(g[0]), float(g[1])) for g in guesses]
    )
    for g in starts:
        inside = all(b[0] <= x <= b[1] for x, b in zip(g, limits, strict=True))
        if len(g) != 2 or not inside:
            raise ConfigError(
                f"starting guess {', '.join(rate(x) for x in g)}: expected a front and a rear "
                f"rate inside the bounds ({rate(limits[0][0])} to {rate(limits[0][1])} front, "
                f"{rate(limits[1][0])} to {rate(limits[1][1])} rear)"
            )
    for w in weights:  # a weight distribution that makes an invalid car fails before any lap
        _car(vehicle, w, *own)

    shared, baseline = against(
        track, vehicle, line, line_label=line_label, mode=schedules, gears=gears
    )
    # geometric steps: the travel goes with 1 / k, so the margins are near linear in log k
    axes = [np.geomspace(lo, hi, grid_points) for lo, hi in limits]
    pairs = [(float(a), float(b)) for b in axes[1] for a in axes[0]]
    grid_jobs = [(w, k) for w in weights for k in pairs]
    n_own = len(weights)
    total = n_own + len(grid_jobs) + len(weights) * len(starts)

    def grid_task(i: int) -> Evaluation:
        if i < n_own:
            return evaluate(shared, vehicle, weights[i], *own, "own")
        w, (kf, kr) = grid_jobs[i - n_own]
        return evaluate(shared, vehicle, w, kf, kr, "grid")

    def told(offset: int) -> Callable[[int, int], None] | None:
        if progress is None:
            return None
        return lambda done, _count: progress(offset + done, total)

    mapped, status = run_tasks(
        grid_task,
        n_own + len(grid_jobs),
        workers=workers,
        scheduler=scheduler,
        progress=told(0),
        stop=stop,
    )
    search_jobs = [(w, g) for w in weights for g in starts]
    searched: list[GuessResult | None] = [None] * len(search_jobs)
    if status == "complete":

        def search_task(i: int) -> GuessResult:
            w, g = search_jobs[i]
            name = f"guess {starts.index(g) + 1}"
            return _search(shared, vehicle, w, g, objective, limits, name)

        searched, status = run_tasks(
            search_task,
            len(search_jobs),
            workers=workers,
            scheduler=scheduler,
            progress=told(n_own + len(grid_jobs)),
            stop=stop,
        )
    studies = []
    for j, w in enumerate(weights):
        grid = [mapped[n_own + j * len(pairs) + k] for k in range(len(pairs))]
        ends = [searched[j * len(starts) + k] for k in range(len(starts))]
        studies.append(
            _conclude(
                w,
                mapped[j],
                [e for e in grid if e is not None],
                [g for g in ends if g is not None],
                objective,
                limits,
                status,
            )
        )
    first = studies[0]
    pick = first.found or first.own
    if pick is not None and pick.ran:
        car = _car(vehicle, pick.weight_front, pick.rate_front, pick.rate_rear)
        lap, won = shared.lap(car)
    else:
        car, lap, won = vehicle, baseline, "own"
    overall = "interrupted" if status == "interrupted" else first.status
    message = "; ".join(f"{w.weight_front:.0%} front: {w.message}" for w in studies)
    return SpringsResult(
        objective,
        limits,
        studies,
        car,
        lap,
        baseline,
        overall,
        message,
        shared.laps.line,
        won,
        shared.laps.gears,
    )


Bounds = tuple[tuple[float, float], tuple[float, float]]


def _bounds(own: tuple[float, float], given) -> Bounds:
    """The front and rear bounds [N/m]: those given, else :data:`BOUNDS_FACTOR` of ``own``."""
    given = (None, None) if given is None else given
    lo, hi = BOUNDS_FACTOR
    front, rear = (
        (k * lo, k * hi) if b is None else (float(b[0]), float(b[1]))
        for b, k in zip(given, own, strict=True)
    )
    return front, rear


def _default_guesses(own, bounds: Bounds) -> list[tuple[float, float]]:
    """The car's own rates (inside the bounds) and four pairs near the bounds' corners."""

    def at(u: float, v: float) -> tuple[float, float]:
        (f0, f1), (r0, r1) = bounds
        return f0 + u * (f1 - f0), r0 + v * (r1 - r0)

    clipped = (
        min(max(own[0], bounds[0][0]), bounds[0][1]),
        min(max(own[1], bounds[1][0]), bounds[1][1]),
    )
    return [clipped, at(0.15, 0.15), at(0.85, 0.85), at(0.15, 0.85), at(0.85, 0.15)]


def _conclude(weight, own, grid, ends, objective, bounds, status) -> WeightResult:
    """A weight distribution's answer from its grid and its searches."""
    if own is None:  # interrupted before its first lap
        own = Evaluation(weight, math.nan, math.nan, "own", message="not run (interrupted)")
    result = WeightResult(weight, own, None, status, "", ends, grid)
    feasible = [e for e in [*grid, *(g.found for g in ends)] if e.feasible]
    state = _bottoms(own)
    if not feasible:
        if status == "interrupted":
            result.message = f"interrupted before a feasible pair was found; {state}"
            return result
        worst = max(grid, key=lambda e: e.margin, default=None)
        near = (
            ""
            if worst is None or not worst.ran  # no lap of the grid ran
            else (
                f"; the least bottoming on the grid, {_mm(-worst.margin)} past the stop, at "
                f"{rate(worst.rate_front)} front, {rate(worst.rate_rear)} rear"
            )
        )
        result.status = "infeasible"
        result.message = (
            f"no rates within the bounds keep the suspension off the bump stops{near}; {state}"
        )
        return result
    if objective == "lap-time":
        times = [e.lap_time for e in grid if e.feasible]
        if times and max(times) - min(times) < FLAT_TOLERANCE:
            result.status = "flat"
            result.message = (
                f"flat: the lap time moves by {(max(times) - min(times)) * 1e3:.3f} ms over the "
                f"feasible rates, so no pair is faster than another; {state}"
            )
            return result
    best = min(feasible, key=lambda e: _objective(e, objective))
    result.found = best
    text = f"{rate(best.rate_front)} front, {rate(best.rate_rear)} rear, {best.lap_time:.3f} s"
    if own.ran:
        text += f" (the car's own springs: {own.lap_time:.3f} s)"
    edges = _at_bounds(best, bounds)
    if edges:
        text += f" (at the {edges}: beyond it might be better still)"
    if status == "interrupted":
        result.message = f"interrupted; the best so far, {text}; {state}"
        return result
    if ends:
        if _agree(ends, objective, bounds):
            result.status = "converged"
            text += f"; the {len(ends)} starting guesses agree"
        else:
            result.status = "guesses disagree"
            text += (
                f"; the {len(ends)} starting guesses end apart (several local optima, or a "
                "search stopped short; see summary.json): the best is taken"
            )
    result.message = f"{text}; {state}"
    return result


def _agree(ends: list[GuessResult], objective: str, bounds) -> bool:
    found = [g.found for g in ends if g.found.feasible]
    if len(found) < len(ends):
        return False
    span = [b[1] - b[0] for b in bounds]
    close = all(
        abs(a.rate_front - b.rate_front) <= AGREE_SHARE * span[0]
        and abs(a.rate_rear - b.rate_rear) <= AGREE_SHARE * span[1]
        for a in found
        for b in found
    )
    values = [_objective(e, objective) for e in found]
    tol = AGREE_STIFFNESS * (span[0] + span[1]) if objective == "stiffness" else AGREE_TIME
    return close or max(values) - min(values) <= tol


def _at_bounds(e: Evaluation, bounds) -> str:
    names = []
    for value, (lo, hi), axle in zip(
        (e.rate_front, e.rate_rear), bounds, ("front", "rear"), strict=True
    ):
        tol = 2 * RATE_TOLERANCE * (hi - lo)
        if value - lo <= tol:
            names.append(f"lower {axle} bound")
        elif hi - value <= tol:
            names.append(f"upper {axle} bound")
    return " and ".join(names)


def _bottoms(own: Evaluation) -> str:
    if not own.ran:
        return f"the car's own springs: {own.message}"
    if own.margin < 0.0:
        return f"the car's own springs bottom out ({_mm(-own.margin)} past the bump stop)"
    return f"the car's own springs stay off the bump stops ({_mm(own.margin)} left)"


def _mm(value: float) -> str:
    return format_quantity(value, "mm", digits=3)
