"""Lap-time sensitivities: what one step of a car parameter is worth, by central differences.

For each parameter and step ``h`` (:mod:`lapsim.studies.parameters`), the lap is simulated
with the parameter at ``x + h`` and ``x - h``, everything else as the car has it; the
sensitivity is ``(T(x + h) - T(x - h)) / 2``, seconds per step as written (``+100rpm`` worth
-0.12 s). The line is fixed (the track's reference line, or a given one) unless a method
re-optimizes it for each evaluation.

The answer is honest about what it measures. A response is flagged not smooth when the two
one-sided differences disagree by more than :data:`SMOOTH_TOLERANCE` of their size (and more
than :data:`NOISE` seconds), or when the car's shift count changes across the three laps: a
gear change appearing or vanishing makes the lap time jump, and a central difference across a
jump is not a derivative. The note says which.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.studies.parameters import Parameter, Step, parameter, with_value

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

#: The parameters studied when none is given, with their steps: the report's table (rev
#: limit, throttle response) and the rest of what a team changes first.
DEFAULT_STEPS: tuple[tuple[str, str], ...] = (
    ("engine.rev_limit", "+100rpm"),
    ("engine.response", "-10%"),
    ("transmission.shift_time", "-10%"),
    ("mass", "-1%"),
    ("engine.power", "+1%"),
    ("aero.drag_area", "-1%"),
    ("aero.lift_area", "+0.05m^2"),
    ("tire.friction", "+1%"),
    ("chassis.cg_height", "-1cm"),
    ("transmission.final_drive", "+1%"),
)
#: One-sided differences that disagree by more than this share of the larger are not smooth.
SMOOTH_TOLERANCE = 0.5
#: Lap-time differences below this are numerical noise for the smoothness test. [s]
NOISE = 1e-4


@dataclass(frozen=True)
class Sensitivity:
    """One parameter's row of a sensitivity table."""

    param: str
    step: str  # as written, e.g. "+100rpm"
    base_value: float  # [SI] (a scale's is 1)
    value_minus: float  # [SI]
    value_plus: float  # [SI]
    shown_minus: str  # the values for people, in the display unit
    shown_plus: str
    lap_time_minus: float  # [s]
    lap_time_plus: float  # [s]
    sensitivity: float  # [s per step]
    smooth: bool
    note: str  # why not smooth, else ""
    shifts: tuple[int, int, int]  # gear changes in the minus, base and plus laps


@dataclass(frozen=True)
class SensitivityResult:
    """A sensitivity table and the lap it is taken about."""

    track: str
    vehicle: str
    lap_time: float  # [s] the car as it is
    line: str  # what the line was: "reference", a file, or "re-optimized by METHOD"
    rows: tuple[Sensitivity, ...]
    evaluations: list[dict[str, Any]] = field(default_factory=list)  # every lap simulated

    def table(self) -> dict[str, list[Any]]:
        """The columns of ``sensitivity.csv``."""
        return {
            "param": [r.param for r in self.rows],
            "step": [r.step for r in self.rows],
            "lap_time_minus_s": [r.lap_time_minus for r in self.rows],
            "lap_time_plus_s": [r.lap_time_plus for r in self.rows],
            "sensitivity_s_per_step": [r.sensitivity for r in self.rows],
            "value_minus": [r.shown_minus for r in self.rows],
            "value_plus": [r.shown_plus for r in self.rows],
            "smooth": [r.smooth for r in self.rows],
            "note": [r.note for r in self.rows],
        }


def parse_steps(items: Sequence[str], where: str = "--param") -> list[tuple[Parameter, Step]]:
    """``PATH=STEP`` items (``engine.rev_limit=+100rpm``) as parameters and steps; errors
    name the item. A parameter may appear once."""
    out: list[tuple[Parameter, Step]] = []
    seen: set[str] = set()
    from lapsim.errors import ConfigError

    for item in items:
        path, sep, step = str(item).partition("=")
        path = path.strip()
        if not sep or not path or not step.strip():
            raise ConfigError(
                f"{where} {item!r}: expected PATH=STEP, e.g. engine.rev_limit=+100rpm"
            )
        if path in seen:
            raise ConfigError(f"{where} {path}: given twice")
        seen.add(path)
        p = parameter(path, where)
        out.append((p, p.parse_step(step, where)))
    return out


def _shift_count(lap: LapResult) -> int:
    return int(np.count_nonzero(np.diff(lap.gear)))


def sensitivity(
    track: Track,
    vehicle: Vehicle,
    steps: Sequence[tuple[Parameter, Step]] | None = None,
    *,
    line: Any = None,
    line_label: str | None = None,
    reoptimize: str | None = None,
    margin: float | None = None,
    progress: Callable[[str], None] | None = None,
    skip_invalid: bool | None = None,
) -> SensitivityResult:
    """The lap-time sensitivity table of ``vehicle`` on ``track``.

    Parameters
    ----------
    steps : sequence of (Parameter, Step), optional
        What to vary and by how much (:func:`parse_steps`); default :data:`DEFAULT_STEPS`,
        less those the car has no value for (a lift area of zero on a car without aero is
        still varied: the step is absolute).
    line : optional
        The line to drive (as :func:`lapsim.simulate.lap.simulate_lap` takes it); default the
        track's reference line.
    reoptimize : str, optional
        A racing-line method (``"mincurv"``, ...): the line is optimized for each car instead.
    progress : callable, optional
        Called with a short text before each parameter.
    skip_invalid : bool, optional
        A step that makes an invalid car (a rev limit past the end of a torque table) gives a
        row without a figure, whose note says why, instead of an error. Default: only for the
        default set (a parameter asked for by name is an error).
    """
    from lapsim.errors import ConfigError
    from lapsim.simulate.lap import simulate_lap

    if skip_invalid is None:
        skip_invalid = steps is None
    if steps is None:
        steps = parse_steps([f"{p}={s}" for p, s in DEFAULT_STEPS])
    evaluations: list[dict[str, Any]] = []

    def lap_of(car: Vehicle, param: str, value: str) -> LapResult:
        if reoptimize is not None:
            from lapsim.optimize.api import optimize_line

            lap = optimize_line(track, car, reoptimize, margin=margin).lap
        else:
            lap = simulate_lap(track, car, line=line, line_label=line_label)
        evaluations.append(
            {
                "param": param,
                "value": value,
                "lap_time_s": lap.lap_time,
                "shifts": _shift_count(lap),
            }
        )
        return lap

    base = lap_of(vehicle, "", "")
    rows = []
    for param, step in steps:
        if progress is not None:
            progress(f"{param.path} {step.text}")
        x = param.value(vehicle)
        if step.relative and x == 0.0:
            raise ConfigError(
                f"--param {param.path}={step.text}: {vehicle.name} has {param.path} = 0, so a "
                "relative step changes nothing; give an absolute step"
            )
        lo, hi = step.new_value(x, -1.0), step.new_value(x, 1.0)
        where = f"--param {param.path}={step.text}"
        try:
            car_lo = with_value(vehicle, param, lo, where)
            car_hi = with_value(vehicle, param, hi, where)
        except ConfigError as exc:
            if not skip_invalid:
                raise
            rows.append(_not_evaluated(param, step, x, lo, hi, str(exc)))
            continue
        lap_lo = lap_of(car_lo, param.path, param.show(lo))
        lap_hi = lap_of(car_hi, param.path, param.show(hi))
        t0, t_lo, t_hi = base.lap_time, lap_lo.lap_time, lap_hi.lap_time
        shifts = (_shift_count(lap_lo), _shift_count(base), _shift_count(lap_hi))
        smooth, note = _smoothness(t_lo, t0, t_hi, shifts)
        rows.append(_row(param, step, x, lo, hi, t_lo, t_hi, smooth, note, shifts))
    label = f"re-optimized by {reoptimize}" if reoptimize else (line_label or "reference")
    return SensitivityResult(
        track=getattr(track, "name", ""),
        vehicle=vehicle.name,
        lap_time=base.lap_time,
        line=label,
        rows=tuple(rows),
        evaluations=evaluations,
    )


def _row(param, step, x, lo, hi, t_lo, t_hi, smooth, note, shifts) -> Sensitivity:
    return Sensitivity(
        param=param.path,
        step=step.text,
        base_value=x,
        value_minus=lo,
        value_plus=hi,
        shown_minus=param.show(lo),
        shown_plus=param.show(hi),
        lap_time_minus=t_lo,
        lap_time_plus=t_hi,
        sensitivity=0.5 * (t_hi - t_lo),
        smooth=smooth,
        note=note,
        shifts=shifts,
    )


def _not_evaluated(param: Parameter, step: Step, x: float, lo: float, hi: float, why: str):
    nan = float("nan")
    return _row(param, step, x, lo, hi, nan, nan, False, f"not evaluated: {why}", (0, 0, 0))


def _smoothness(
    t_lo: float, t0: float, t_hi: float, shifts: tuple[int, int, int]
) -> tuple[bool, str]:
    """Whether the lap time is smooth across the three laps, and if not, why."""
    notes = []
    if len(set(shifts)) > 1:
        notes.append(f"gear changes per lap {shifts[0]}/{shifts[1]}/{shifts[2]} (minus/base/plus)")
    back, ahead = t0 - t_lo, t_hi - t0
    big = max(abs(back), abs(ahead))
    if abs(ahead - back) > max(SMOOTH_TOLERANCE * big, NOISE):
        notes.append(
            f"one-sided differences {back:+.4f} s and {ahead:+.4f} s disagree (a jump, not a slope)"
        )
    return not notes, "; ".join(notes)
