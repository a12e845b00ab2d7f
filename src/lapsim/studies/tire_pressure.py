"""Tyre pressure for a track: the lap time over the pressure range of the tyre's grip surface.

The pressure changes the lap through the grip factor ``f(p, v)`` of the tyre's response
surface (:mod:`lapsim.vehicle.grip_surface`), so only where grip limits the car: in corners,
under braking, and where traction limits the drive. The search, in three parts:

1. **A sweep** of :data:`SWEEP_POINTS` pressures over the bounds (the surface's valid range
   unless narrowed). If the lap times it gives differ by less than :data:`FLAT_TOLERANCE`, the
   lap does not depend on the pressure ("flat": grip never limits the car, or the surface does
   not change with pressure) and no optimum is claimed.
2. **From each starting guess** (default: both bounds and the middle), a descent over the
   sweep's points to a local minimum, then a bounded Brent minimization
   (:func:`scipy.optimize.minimize_scalar`) between that point's neighbours, to
   :data:`PRESSURE_TOLERANCE`. Each search reuses the sweep's laps (not another search's:
   the searches run in parallel).
3. **The guesses must agree**: their optima within :data:`AGREE_PRESSURE` of each other, or
   their lap times within :data:`AGREE_TIME`. If they do not, the lap time has several local
   minima over the range; the best is the answer, and the status says so.

The answer is never worse than the best pressure of the sweep. Every lap run is recorded
(a pressure two searches both tried, once). The sweep's laps, then the searches (one task
per guess), run on the study engine (:mod:`lapsim.studies.engine`): local threads, or a Dask
cluster; the result is the same either way.

Every lap drives the study's one line, by default the minimum-curvature line of the car as it
is (:mod:`lapsim.studies.line`), and is the fastest of the car's lap on its own gear schedule
and on the schedule of the car as it is (:class:`lapsim.studies.schedules.Against`); the
evaluations say which won.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.units import format_quantity, from_si

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
    from lapsim.studies.line import StudyLine
    from lapsim.studies.schedules import Against, Timed
    from lapsim.vehicle.config import Vehicle

#: Pressures of the sweep over the bounds (1 psi apart over 17-35 psi).
SWEEP_POINTS = 19
#: Lap times of the sweep closer than this make the lap flat in the pressure. [s]
FLAT_TOLERANCE = 1e-3
#: The bounded minimization ends within this pressure (0.01 psi). [Pa]
PRESSURE_TOLERANCE = 68.9476
#: Optima of the starting guesses within this pressure agree (0.1 psi). [Pa]
AGREE_PRESSURE = 689.476
#: ... or within this lap time. [s]
AGREE_TIME = 1e-4


@dataclass
class GuessResult:
    """Where one starting guess ended."""

    guess: float  # [Pa]
    pressure: float  # [Pa]
    lap_time: float  # [s]
    laps: int  # laps its search ran (those of the sweep not counted)


@dataclass
class PressureResult:
    """The pressure found, its lap, the car's own, the guesses and every lap run."""

    vehicle: Vehicle  # the car at the pressure found (the car's own when flat)
    lap: LapResult
    baseline: LapResult
    pressure: float | None  # [Pa]; None when the lap is flat in the pressure
    baseline_pressure: float  # [Pa]
    bounds: tuple[float, float]  # [Pa]
    status: str  # "converged", "flat", "guesses disagree" or "interrupted"
    message: str
    guesses: list[GuessResult] = field(default_factory=list)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    line: StudyLine | None = None  # the line every lap drove
    schedule: str = "own"  # whose gear schedule ``lap`` is on ("own", the car as it is)
    gears: str = "driver"  # each car's own schedule: "driver" or "optimal"

    @property
    def time_gained(self) -> float:
        """[s] the car's own lap time less the one found."""
        return self.baseline.lap_time - self.lap.lap_time


def psi(pressure: float) -> str:
    """A pressure for people: ``20.7 psi``."""
    return format_quantity(pressure, "psi", digits=4)


def pressure_bounds(
    vehicle: Vehicle, bounds: tuple[float, float] | None
) -> tuple[float, float, float]:
    """The pressures a search may try, ``(lo, hi, tol)`` [Pa]: ``bounds``, or the tyre's grip
    surface's valid range, and the tolerance of a check against them. A car without a grip
    surface, or bounds outside its range, are errors."""
    from lapsim.errors import ConfigError

    surface = vehicle.tire.grip_surface
    if surface is None:
        raise ConfigError(
            f"{vehicle.name}: its tire has no grip_surface, so the pressure does not change its "
            "grip; give [tire.grip_surface] (lapsim fit-tire makes one from measurements)"
        )
    valid = (float(surface.pressure_range[0]), float(surface.pressure_range[1]))
    lo, hi = valid if bounds is None else (float(bounds[0]), float(bounds[1]))
    tol = 1e-9 * valid[1]
    if not (valid[0] - tol <= lo < hi <= valid[1] + tol):
        raise ConfigError(
            f"pressure bounds {psi(lo)} to {psi(hi)}: expected a range inside the grip "
            f"surface's valid range {psi(valid[0])} to {psi(valid[1])}"
        )
    return lo, hi, tol


def optimize_pressure(
    where: Any,
    vehicle: Vehicle,
    *,
    guesses: Sequence[float] | None = None,
    bounds: tuple[float, float] | None = None,
    line: Any = None,
    line_label: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    stop: Callable[[], bool] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    schedules: str = "faster",
    gears: str = "driver",
) -> PressureResult:
    """The tyre pressure of ``vehicle`` for the least lap time on ``where`` (see the module's
    text).

    Parameters
    ----------
    guesses : sequence of float, optional
        Starting pressures [Pa], inside the bounds; default the bounds and their middle.
    bounds : (float, float), optional
        The pressures allowed [Pa], inside the grip surface's valid range; default that range.
    line, line_label :
        The line every lap drives (:func:`lapsim.studies.line.study_line`): default the
        minimum-curvature line of the car as it is.
    progress : callable, optional
        Called after each lap of the sweep and each search from a guess with
        ``{"evaluations", "pressure", "lap_time"}``.
    stop : callable, optional
        Asked as laps end: ``True`` lets the running ones finish and ends the search
        ("interrupted"; the best so far is kept).
    workers, scheduler :
        Where the laps run (:func:`lapsim.studies.engine.run_tasks`): ``workers`` local
        threads (default the machine's cores), or the Dask cluster at ``scheduler``.
    schedules : {"faster", "all", "own"}
        Each pressure's lap is the fastest on its own gear schedule and the car as it is's
        (:class:`lapsim.studies.schedules.Against`; ``"own"``: its own only).
    gears : {"driver", "optimal"}
        Each car's own gear schedule (:func:`lapsim.studies.schedules.course`): the driver
        model's gears, or its least-time schedule.
    """
    from lapsim.errors import ConfigError
    from lapsim.studies.engine import run_tasks
    from lapsim.studies.schedules import against

    lo, hi, tol = pressure_bounds(vehicle, bounds)
    starts = [lo, 0.5 * (lo + hi), hi] if guesses is None else [float(g) for g in guesses]
    for g in starts:
        if not (math.isfinite(g) and lo - tol <= g <= hi + tol):
            raise ConfigError(
                f"starting guess {psi(g) if math.isfinite(g) else g}: expected a pressure "
                f"from {psi(lo)} to {psi(hi)}"
            )
    if not starts:
        raise ConfigError("give at least one starting guess")
    shared, baseline = against(
        where, vehicle, line, line_label=line_label, mode=schedules, gears=gears
    )
    laps = _PressureLaps(shared, vehicle, lo, hi)
    baseline_p = float(vehicle.tire.pressure)
    grid = np.linspace(lo, hi, SWEEP_POINTS)
    evaluations: list[dict[str, Any]] = []

    def record(pressure: float, lap: Timed, source: str) -> None:
        evaluations.append(
            {
                "evaluation": len(evaluations) + 1,
                "source": source,
                "pressure_psi": from_si(pressure, "psi"),
                "pressure_kpa": pressure / 1e3,
                "lap_time_s": lap.lap_time,
                "schedule": lap.schedule,
            }
        )

    laps_run = [0]  # laps run so far, for progress

    def swept(index: int, lap: Timed) -> None:
        laps_run[0] += 1
        if progress is not None:
            progress(
                {"evaluations": laps_run[0], "pressure": grid[index], "lap_time": lap.lap_time}
            )

    times, status = run_tasks(
        _SweepLap(laps, tuple(grid.tolist())),
        len(grid),
        workers=workers,
        scheduler=scheduler,
        stop=stop,
        on_result=swept,
    )
    known: dict[float, tuple[float, float]] = {}  # every lap run: key -> (pressure, lap time)
    for p, t in zip(grid, times, strict=True):
        if t is not None:
            known[laps.key(p)] = (laps.clip(p), t.lap_time)
            record(laps.clip(p), t, "sweep")
    if status != "complete":
        return _ended(vehicle, baseline, laps, known, evaluations, [], "interrupted")
    sweep = np.array([t.lap_time for t in times if t is not None], dtype=float)
    if float(np.ptp(sweep)) < FLAT_TOLERANCE:
        message = (
            f"flat: the lap time changes by {np.ptp(sweep) * 1e3:.3f} ms over {psi(lo)} to "
            f"{psi(hi)}; grip never limits this car on this line, or its grip surface does not "
            "change with pressure, so no pressure is better than another"
        )
        return PressureResult(
            vehicle=vehicle,
            lap=baseline,
            baseline=baseline,
            pressure=None,
            baseline_pressure=baseline_p,
            bounds=(lo, hi),
            status="flat",
            message=message,
            evaluations=evaluations,
            line=shared.laps.line,
            gears=gears,
        )

    def searched(index: int, found: _Search) -> None:
        laps_run[0] += len(found.laps)
        if progress is not None:
            progress(
                {
                    "evaluations": laps_run[0],
                    "pressure": found.pressure,
                    "lap_time": found.lap_time,
                }
            )

    searches = _GuessSearch(laps, tuple(starts), tuple(grid.tolist()), tuple(sweep.tolist()))
    ends, status = run_tasks(
        searches,
        len(starts),
        workers=workers,
        scheduler=scheduler,
        stop=stop,
        on_result=searched,
    )
    guessed: list[GuessResult] = []
    for g, found in zip(starts, ends, strict=True):
        if found is None:
            continue
        for p, t in found.laps:  # in the order it ran them; a pressure run before is not new
            if laps.key(p) not in known:
                known[laps.key(p)] = (p, t.lap_time)
                record(p, t, f"guess {psi(g)}")
        guessed.append(GuessResult(g, found.pressure, found.lap_time, len(found.laps)))
    if status != "complete":
        return _ended(vehicle, baseline, laps, known, evaluations, guessed, "interrupted")
    return _ended(vehicle, baseline, laps, known, evaluations, guessed, "converged")


class _PressureLaps:
    """The lap time of the car at a pressure (clipped to the bounds): what every task of the
    search runs. Picklable, for Dask workers."""

    def __init__(self, shared: Against, vehicle, lo, hi):
        from lapsim.studies.parameters import parameter

        self.shared, self.vehicle = shared, vehicle
        self.lo, self.hi = lo, hi
        self.param = parameter("tire.pressure")

    def clip(self, p: float) -> float:
        """The pressure a lap at ``p`` runs at: ``p`` within the bounds. [Pa]"""
        return min(max(float(p), self.lo), self.hi)

    def key(self, p: float) -> float:
        """The key of a lap at ``p`` among the laps run (to 1e-6 Pa). [Pa]"""
        return round(self.clip(p), 6)

    def car(self, p: float) -> Vehicle:
        from lapsim.studies.parameters import with_value

        return with_value(self.vehicle, self.param, self.clip(p), "tire.pressure")

    def timed(self, p: float) -> Timed:
        """The fastest lap time at ``p`` and whose schedule it is on."""
        return self.shared.timed(self.car(p))

    def lap(self, p: float) -> tuple[LapResult, str]:
        """The fastest whole lap at ``p`` and whose schedule it is on."""
        return self.shared.lap(self.car(p))


@dataclass(frozen=True)
class _SweepLap:
    """Task: the lap at the sweep's pressure ``index``."""

    laps: _PressureLaps
    grid: tuple[float, ...]  # [Pa]

    def __call__(self, index: int) -> Timed:
        return self.laps.timed(self.grid[index])


@dataclass(frozen=True)
class _Search:
    """Where the search from one guess ended, and the laps it ran (pressure, lap time) that
    the sweep had not."""

    pressure: float  # [Pa]
    lap_time: float  # [s]
    laps: list[tuple[float, Timed]]


@dataclass(frozen=True)
class _GuessSearch:
    """Task: the search from guess ``index`` (:func:`_from_guess`), reusing the sweep's laps."""

    laps: _PressureLaps
    guesses: tuple[float, ...]  # [Pa]
    grid: tuple[float, ...]  # [Pa]
    times: tuple[float, ...]  # [s] the sweep's

    def __call__(self, index: int) -> _Search:
        seen = {self.laps.key(p): t for p, t in zip(self.grid, self.times, strict=True)}
        ran: list[tuple[float, Timed]] = []

        def lap_time(p: float) -> float:
            key = self.laps.key(p)
            if key not in seen:
                lap = self.laps.timed(p)
                seen[key] = lap.lap_time
                ran.append((self.laps.clip(p), lap))
            return seen[key]

        p, t = _from_guess(self.guesses[index], np.array(self.grid), np.array(self.times), lap_time)
        return _Search(p, t, ran)


def _from_guess(
    guess: float, grid: np.ndarray, sweep: np.ndarray, lap_time: Callable[[float], float]
) -> tuple[float, float]:
    """From ``guess``: down the sweep's points to a local minimum, then a bounded Brent
    minimization between its neighbours. Returns ``(pressure, lap time)``."""
    from scipy.optimize import minimize_scalar

    k = int(np.argmin(np.abs(grid - guess)))
    while True:
        lower = [j for j in (k - 1, k + 1) if 0 <= j < len(grid) and sweep[j] < sweep[k]]
        if not lower:
            break
        k = min(lower, key=lambda j: sweep[j])
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    res = minimize_scalar(
        lap_time, bounds=(a, b), method="bounded", options={"xatol": PRESSURE_TOLERANCE}
    )
    p, t = float(res.x), float(res.fun)
    if sweep[k] <= t:  # Brent never returns worse than the point it was bracketed about
        p, t = float(grid[k]), float(sweep[k])
    return p, t


def _ended(vehicle, baseline, laps, known, evaluations, guesses, status) -> PressureResult:
    """The result from the laps run (``known``: key -> (pressure, lap time)): the best of
    them, its lap run again here (the tasks return lap times only)."""
    lo, hi = laps.lo, laps.hi
    if not known:
        return PressureResult(
            vehicle=vehicle,
            lap=baseline,
            baseline=baseline,
            pressure=None,
            baseline_pressure=float(vehicle.tire.pressure),
            bounds=(lo, hi),
            status=status,
            message="interrupted before any pressure was tried: the car's own is kept",
            guesses=list(guesses),
            evaluations=evaluations,
            line=laps.shared.laps.line,
            gears=laps.shared.laps.gears,
        )
    best = min(known.values(), key=lambda known_lap: known_lap[1])[0]  # [Pa]
    car = laps.car(best)
    lap, won = laps.lap(best)
    message = f"{psi(best)}: {lap.lap_time:.3f} s"
    if min(best - lo, hi - best) <= PRESSURE_TOLERANCE:
        edge = "lower" if best - lo <= PRESSURE_TOLERANCE else "upper"
        message += f" (at the {edge} bound: a pressure beyond it might be faster still)"
    if status == "interrupted":
        message = f"interrupted after {len(evaluations)} laps; the best so far, {message}"
    elif guesses:
        ps = [gr.pressure for gr in guesses]
        ts = [gr.lap_time for gr in guesses]
        agree = max(ps) - min(ps) <= AGREE_PRESSURE or max(ts) - min(ts) <= AGREE_TIME
        found = ", ".join(f"{psi(gr.guess)} -> {psi(gr.pressure)}" for gr in guesses)
        if agree:
            message = f"{message}; the starting guesses agree ({found})"
        else:
            status = "guesses disagree"
            message = (
                f"{message}; the lap time has several local minima over the range: the "
                f"starting guesses end apart ({found}), the best is taken"
            )
    return PressureResult(
        vehicle=car,
        lap=lap,
        baseline=baseline,
        pressure=float(best),
        baseline_pressure=float(vehicle.tire.pressure),
        bounds=(lo, hi),
        status=status,
        message=message,
        guesses=list(guesses),
        evaluations=evaluations,
        line=laps.shared.laps.line,
        gears=laps.shared.laps.gears,
        schedule=won,
    )
