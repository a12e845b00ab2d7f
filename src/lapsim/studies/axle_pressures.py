"""Front and rear tyre pressures for a track, for a car whose file sets them per axle
(``tire.pressure`` the front, ``tire.pressure_rear`` the rear).

Each axle's grip factor is the tyre's grip surface at that axle's pressure, so the two
pressures change the lap separately: through the front axle's grip where it saturates first
(turn-in, the front-limited corners), through the rear's where it does. The search is
:mod:`lapsim.studies.tire_pressure`'s in two dimensions:

1. **A grid** of :data:`GRID_POINTS` x :data:`GRID_POINTS` pressure pairs over the bounds. If
   its lap times differ by less than :data:`~lapsim.studies.tire_pressure.FLAT_TOLERANCE`,
   the lap is flat in the pressures and no pair is claimed.
2. **From each starting pair** (default: the grid's corners and its middle), down the grid to
   a local minimum of its lap times, then a bounded Powell search (:func:`scipy.optimize.
   minimize`, in coordinates scaled to the bounds: a Brent line search along each direction)
   to :data:`PRESSURE_TOLERANCE`.
3. **The guesses must agree**: their pairs within
   :data:`~lapsim.studies.tire_pressure.AGREE_PRESSURE` on both axles, or their lap times
   within :data:`~lapsim.studies.tire_pressure.AGREE_TIME`; else the best is taken and the
   status says so.

The answer is never worse than the grid's best pair. The grid's laps and the searches run on
the study engine (:func:`lapsim.studies.engine.run_tasks`). Each lap is driven as
:mod:`lapsim.studies.tire_pressure`'s: on the study's line, the fastest on the car's own gear
schedule and the schedule of the car as it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.errors import ConfigError
from lapsim.studies.tire_pressure import (
    AGREE_PRESSURE,
    AGREE_TIME,
    FLAT_TOLERANCE,
    pressure_bounds,
    psi,
)
from lapsim.units import from_si

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
    from lapsim.studies.line import StudyLine
    from lapsim.studies.schedules import Against, Timed
    from lapsim.vehicle.config import Vehicle

#: Pressures per axle of the grid.
GRID_POINTS = 7
#: The searches end within this pressure (0.01 psi). [Pa]
PRESSURE_TOLERANCE = 68.9476
#: Most laps of one search.
MAX_LAPS = 200

Pair = tuple[float, float]


@dataclass
class AxleGuess:
    """Where the search from one starting pair ended."""

    guess: Pair  # [Pa] front, rear
    pressures: Pair  # [Pa]
    lap_time: float  # [s]
    laps: int  # laps it ran that the grid had not


@dataclass
class AxlePressureResult:
    """The pair found, its lap, the car's own, the guesses and every lap run."""

    vehicle: Vehicle  # the car at the pair found (the car's own when flat)
    lap: LapResult
    baseline: LapResult
    pressures: Pair | None  # [Pa] front, rear; None when flat
    baseline_pressures: Pair  # [Pa]
    bounds: Pair  # [Pa] the same for both axles
    status: str  # "converged", "flat", "guesses disagree" or "interrupted"
    message: str
    guesses: list[AxleGuess] = field(default_factory=list)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    grid: list[tuple[float, float, float]] = field(default_factory=list)  # (front, rear, time)
    line: StudyLine | None = None  # the line every lap drove
    schedule: str = "own"  # whose gear schedule ``lap`` is on ("own", the car as it is)
    gears: str = "driver"  # each car's own schedule: "driver" or "optimal"

    @property
    def time_gained(self) -> float:
        """[s] the car's own lap time less the one found."""
        return self.baseline.lap_time - self.lap.lap_time


def pair_fields(pair: Pair, prefix: str = "pressure", digits: int | None = None) -> dict:
    """A front and rear pressure [Pa] as unit-suffixed fields (``pressure_front_psi``,
    ``pressure_rear_psi``, ``..._kpa``), rounded to ``digits`` decimals if given."""
    fields = {
        f"{prefix}_{axle}_{name}": from_si(value, "psi") if name == "psi" else value / 1e3
        for name in ("psi", "kpa")
        for axle, value in (("front", pair[0]), ("rear", pair[1]))
    }
    return fields if digits is None else {k: round(v, digits) for k, v in fields.items()}


def pair_text(pair: Pair) -> str:
    """A pressure pair for people: ``30.5/28 psi``."""
    return f"{from_si(pair[0], 'psi'):.4g}/{from_si(pair[1], 'psi'):.4g} psi"


class _Laps:
    """The lap time of the car at a pressure pair (clipped to the bounds). Picklable."""

    def __init__(self, shared: Against, vehicle, lo, hi):
        from lapsim.studies.parameters import parameter

        self.shared, self.vehicle = shared, vehicle
        self.lo, self.hi = lo, hi
        self.params = (parameter("tire.pressure"), parameter("tire.pressure_rear"))

    def clip(self, pair: Sequence[float]) -> Pair:
        return (
            min(max(float(pair[0]), self.lo), self.hi),
            min(max(float(pair[1]), self.lo), self.hi),
        )

    def key(self, pair: Sequence[float]) -> Pair:
        front, rear = self.clip(pair)
        return round(front, 6), round(rear, 6)

    def car(self, pair: Sequence[float]) -> Vehicle:
        from lapsim.studies.parameters import with_values

        front, rear = self.clip(pair)
        return with_values(self.vehicle, [(self.params[0], front), (self.params[1], rear)])

    def timed(self, pair: Sequence[float]) -> Timed:
        """The fastest lap time at ``pair`` and whose schedule it is on."""
        return self.shared.timed(self.car(pair))

    def lap(self, pair: Sequence[float]) -> tuple[LapResult, str]:
        """The fastest whole lap at ``pair`` and whose schedule it is on."""
        return self.shared.lap(self.car(pair))


@dataclass(frozen=True)
class _GridLap:
    """Task: the lap at the grid's pair ``index``."""

    laps: _Laps
    pairs: tuple[Pair, ...]

    def __call__(self, index: int) -> Timed:
        return self.laps.timed(self.pairs[index])


@dataclass(frozen=True)
class _Found:
    pressures: Pair
    lap_time: float
    laps: list[tuple[Pair, Timed]]  # the laps it ran that the grid had not


@dataclass(frozen=True)
class _Search:
    """Task: the Powell search from start ``index``, reusing the grid's laps."""

    laps: _Laps
    starts: tuple[Pair, ...]  # where the guesses' descents on the grid ended
    known: tuple[tuple[Pair, float], ...]  # the grid's (pair, lap time)

    def __call__(self, index: int) -> _Found:
        from scipy.optimize import minimize

        seen = {self.laps.key(p): t for p, t in self.known}
        ran: list[tuple[Pair, Timed]] = []
        lo, span = self.laps.lo, self.laps.hi - self.laps.lo

        def lap_time(u) -> float:
            pair = self.laps.clip((lo + u[0] * span, lo + u[1] * span))
            key = self.laps.key(pair)
            if key not in seen:
                lap = self.laps.timed(pair)
                seen[key] = lap.lap_time
                ran.append((pair, lap))
            return seen[key]

        start = np.array([(g - lo) / span for g in self.starts[index]])
        minimize(
            lap_time,
            np.clip(start, 0.0, 1.0),
            method="Powell",
            bounds=[(0.0, 1.0), (0.0, 1.0)],
            options={"xtol": PRESSURE_TOLERANCE / span, "ftol": 1e-9, "maxfev": MAX_LAPS},
        )
        best = min(seen, key=lambda k: seen[k])  # never worse than the grid or a point it ran
        return _Found(best, seen[best], ran)


def _descend(guess: Pair, known: Sequence[tuple[Pair, float]]) -> Pair:
    """From the grid pair nearest ``guess``, down the grid (to the fastest of the 8
    neighbours while one is faster) to a local minimum of the grid's lap times."""
    fronts = sorted({p[0] for p, _ in known})
    rears = sorted({p[1] for p, _ in known})
    times = {(fronts.index(p[0]), rears.index(p[1])): t for p, t in known}
    i = int(np.argmin([abs(f - guess[0]) for f in fronts]))
    j = int(np.argmin([abs(r - guess[1]) for r in rears]))
    while True:
        around = [
            (i + di, j + dj)
            for di in (-1, 0, 1)
            for dj in (-1, 0, 1)
            if (di or dj) and (i + di, j + dj) in times
        ]
        best = min(around, key=times.__getitem__, default=None)
        if best is None or times[best] >= times[(i, j)]:
            return fronts[i], rears[j]
        i, j = best


def optimize_axle_pressures(
    where: Any,
    vehicle: Vehicle,
    *,
    guesses: Sequence[Pair] | None = None,
    bounds: Pair | None = None,
    line: Any = None,
    line_label: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    stop: Callable[[], bool] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    schedules: str = "faster",
    gears: str = "driver",
) -> AxlePressureResult:
    """The front and rear tyre pressures of ``vehicle`` for the least lap time on ``where``
    (see the module's text). ``bounds`` [Pa] hold for both axles (default the grip surface's
    valid range); ``guesses`` are (front, rear) pairs [Pa]; the rest as
    :func:`lapsim.studies.tire_pressure.optimize_pressure` (``gears`` too)."""
    from lapsim.studies.engine import run_tasks
    from lapsim.studies.schedules import against

    tire = vehicle.tire
    lo, hi, tol = pressure_bounds(vehicle, bounds)
    mid = 0.5 * (lo + hi)
    starts = (
        [(lo, lo), (hi, hi), (mid, mid), (lo, hi), (hi, lo)]
        if guesses is None
        else [(float(g[0]), float(g[1])) for g in guesses]
    )
    if not starts:
        raise ConfigError("give at least one starting guess")
    for g in starts:
        if not all(math.isfinite(x) and lo - tol <= x <= hi + tol for x in g):
            raise ConfigError(
                f"starting guess {pair_text(g)}: expected a front and a rear pressure from "
                f"{psi(lo)} to {psi(hi)}"
            )
    shared, baseline = against(
        where, vehicle, line, line_label=line_label, mode=schedules, gears=gears
    )
    laps = _Laps(shared, vehicle, lo, hi)
    own = (float(tire.axle_pressure()), float(tire.axle_pressure(rear=True)))
    axis = np.linspace(lo, hi, GRID_POINTS)
    pairs = tuple((float(f), float(r)) for r in axis for f in axis)
    evaluations: list[dict[str, Any]] = []
    known: dict[Pair, tuple[Pair, float]] = {}

    def record(pair: Pair, lap: Timed, source: str) -> None:
        if laps.key(pair) in known:
            return
        known[laps.key(pair)] = (pair, lap.lap_time)
        evaluations.append(
            {
                "evaluation": len(evaluations) + 1,
                "source": source,
                **pair_fields(pair),
                "lap_time_s": lap.lap_time,
                "schedule": lap.schedule,
            }
        )

    count = [0]

    def told(pair: Pair, lap_time: float, laps_run: int = 1) -> None:
        count[0] += laps_run
        if progress is not None:
            progress({"evaluations": count[0], "pressure": pair, "lap_time": lap_time})

    times, status = run_tasks(
        _GridLap(laps, pairs),
        len(pairs),
        workers=workers,
        scheduler=scheduler,
        stop=stop,
        on_result=lambda i, t: told(pairs[i], t.lap_time),
    )
    for p, t in zip(pairs, times, strict=True):
        if t is not None:
            record(p, t, "grid")
    grid = [(p[0], p[1], t.lap_time) for p, t in zip(pairs, times, strict=True) if t is not None]

    def result(status: str, message: str, found: list[AxleGuess]) -> AxlePressureResult:
        return _ended(
            vehicle, laps, baseline, own, (lo, hi), known, evaluations, grid, found, status, message
        )

    if status != "complete":
        return result("interrupted", "", [])
    spread = max(t for _, _, t in grid) - min(t for _, _, t in grid)
    if spread < FLAT_TOLERANCE:
        message = (
            f"flat: the lap time changes by {spread * 1e3:.3f} ms over {psi(lo)} to {psi(hi)} "
            "on both axles; grip never limits this car on this line, or its grip surface does "
            "not change with pressure, so no pair is better than another"
        )
        return AxlePressureResult(
            vehicle,
            baseline,
            baseline,
            None,
            own,
            (lo, hi),
            "flat",
            message,
            [],
            evaluations,
            grid,
            shared.laps.line,
            gears=shared.laps.gears,
        )
    known_grid = tuple((p, t) for p, t in known.values())
    # guesses whose descents on the grid end at the same pair share one search
    begins = [_descend(g, known_grid) for g in starts]
    unique = sorted(set(begins))
    ends, status = run_tasks(
        _Search(laps, tuple(unique), known_grid),
        len(unique),
        workers=workers,
        scheduler=scheduler,
        stop=stop,
        on_result=lambda i, f: told(f.pressures, f.lap_time, len(f.laps)),
    )
    found: list[AxleGuess] = []
    for g, begin in zip(starts, begins, strict=True):
        end = ends[unique.index(begin)]
        if end is None:
            continue
        for pair, t in end.laps:
            record(pair, t, f"guess {pair_text(g)}")
        found.append(AxleGuess(g, end.pressures, end.lap_time, len(end.laps)))
    return result("interrupted" if status != "complete" else "converged", "", found)


def _ended(
    vehicle, laps, baseline, own, bounds, known, evaluations, grid, found, status, message
) -> AxlePressureResult:
    """The result from the laps run: the best of them."""
    if not known:
        return AxlePressureResult(
            vehicle,
            baseline,
            baseline,
            None,
            own,
            bounds,
            status,
            "interrupted before any pressure was tried: the car's own are kept",
            found,
            evaluations,
            grid,
            laps.shared.laps.line,
            gears=laps.shared.laps.gears,
        )
    pair, lap_time = min(known.values(), key=lambda v: v[1])
    text = f"{pair_text(pair)}: {lap_time:.3f} s"
    lo, hi = bounds
    edges = [
        f"the {'lower' if x - lo <= PRESSURE_TOLERANCE else 'upper'} {axle} bound"
        for x, axle in zip(pair, ("front", "rear"), strict=True)
        if min(x - lo, hi - x) <= PRESSURE_TOLERANCE
    ]
    if edges:
        text += f" (at {' and '.join(edges)}: beyond it might be faster still)"
    if status == "interrupted":
        text = f"interrupted after {len(evaluations)} laps; the best so far, {text}"
    elif found:
        fronts = [g.pressures[0] for g in found]
        rears = [g.pressures[1] for g in found]
        times = [g.lap_time for g in found]
        agree = (
            max(fronts) - min(fronts) <= AGREE_PRESSURE
            and max(rears) - min(rears) <= AGREE_PRESSURE
        ) or max(times) - min(times) <= AGREE_TIME
        if agree:
            text += f"; the {len(found)} starting guesses agree"
        else:
            status = "guesses disagree"
            text += (
                f"; the lap time has several local minima: the {len(found)} starting guesses "
                "end apart (see summary.json), the best is taken"
            )
    car = laps.car(pair)
    lap, won = laps.lap(pair)
    return AxlePressureResult(
        car,
        lap,
        baseline,
        pair,
        own,
        bounds,
        status,
        message or text,
        found,
        evaluations,
        grid,
        laps.shared.laps.line,
        won,
        laps.shared.laps.gears,
    )
