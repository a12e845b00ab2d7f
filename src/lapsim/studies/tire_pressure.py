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
   :data:`PRESSURE_TOLERANCE`.
3. **The guesses must agree**: their optima within :data:`AGREE_PRESSURE` of each other, or
   their lap times within :data:`AGREE_TIME`. If they do not, the lap time has several local
   minima over the range; the best is the answer, and the status says so.

The answer is never worse than the best pressure of the sweep. Every lap run is recorded.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.units import format_quantity, from_si

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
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
    laps: int  # laps its search ran (those the sweep had already run not counted)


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

    @property
    def time_gained(self) -> float:
        """[s] the car's own lap time less the one found."""
        return self.baseline.lap_time - self.lap.lap_time


def psi(pressure: float) -> str:
    """A pressure for people: ``20.7 psi``."""
    return format_quantity(pressure, "psi", digits=4)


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
        The line to drive, as :func:`lapsim.simulate.lap.simulate_lap` takes it.
    progress : callable, optional
        Called after each lap with ``{"evaluations", "pressure", "lap_time"}``.
    stop : callable, optional
        Asked between laps: ``True`` ends the search ("interrupted"; the best so far is kept).
    """
    from lapsim.errors import ConfigError
    from lapsim.simulate.lap import simulate_lap
    from lapsim.studies.parameters import parameter, with_value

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
    starts = [lo, 0.5 * (lo + hi), hi] if guesses is None else [float(g) for g in guesses]
    for g in starts:
        if not (math.isfinite(g) and lo - tol <= g <= hi + tol):
            raise ConfigError(
                f"starting guess {psi(g) if math.isfinite(g) else g}: expected a pressure "
                f"from {psi(lo)} to {psi(hi)}"
            )
    if not starts:
        raise ConfigError("give at least one starting guess")
    p_param = parameter("tire.pressure")
    evaluations: list[dict[str, Any]] = []
    laps: dict[float, LapResult] = {}

    def lap_at(p: float, source: str) -> float:
        p = min(max(float(p), lo), hi)
        key = round(p, 6)
        if key not in laps:
            car = with_value(vehicle, p_param, p, "tire.pressure")
            laps[key] = simulate_lap(where, car, line=line, line_label=line_label)
            t = laps[key].lap_time
            evaluations.append(
                {
                    "evaluation": len(evaluations) + 1,
                    "source": source,
                    "pressure_psi": from_si(p, "psi"),
                    "pressure_kpa": p / 1e3,
                    "lap_time_s": t,
                }
            )
            if progress is not None:
                progress({"evaluations": len(evaluations), "pressure": p, "lap_time": t})
        return laps[key].lap_time

    def stopped() -> bool:
        return stop is not None and stop()

    baseline_p = float(vehicle.tire.pressure)
    baseline = simulate_lap(where, vehicle, line=line, line_label=line_label)
    grid = np.linspace(lo, hi, SWEEP_POINTS)
    times = []
    for p in grid:
        if stopped():
            break
        times.append(lap_at(p, "sweep"))
    if len(times) < len(grid):
        return _ended(vehicle, baseline, laps, evaluations, lo, hi, [], "interrupted")
    sweep = np.array(times)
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
        )
    ended: list[GuessResult] = []
    for g in starts:
        if stopped():
            return _ended(vehicle, baseline, laps, evaluations, lo, hi, ended, "interrupted")
        before = len(evaluations)
        p_best, t_best = _from_guess(
            g, grid, sweep, functools.partial(lap_at, source=f"guess {psi(g)}")
        )
        ended.append(GuessResult(g, p_best, t_best, len(evaluations) - before))
    return _ended(vehicle, baseline, laps, evaluations, lo, hi, ended, "converged")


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


def _ended(vehicle, baseline, laps, evaluations, lo, hi, guesses, status) -> PressureResult:
    """The result from the laps run: the best of them."""
    from lapsim.studies.parameters import parameter, with_value

    if not laps:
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
        )
    key = min(laps, key=lambda k: laps[k].lap_time)
    car = with_value(vehicle, parameter("tire.pressure"), key)
    message = f"{psi(key)}: {laps[key].lap_time:.3f} s"
    if min(key - lo, hi - key) <= PRESSURE_TOLERANCE:
        edge = "lower" if key - lo <= PRESSURE_TOLERANCE else "upper"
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
        lap=laps[key],
        baseline=baseline,
        pressure=float(key),
        baseline_pressure=float(vehicle.tire.pressure),
        bounds=(lo, hi),
        status=status,
        message=message,
        guesses=list(guesses),
        evaluations=evaluations,
    )
