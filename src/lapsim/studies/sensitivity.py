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

from lapsim.studies.parameters import Parameter, Step, parameter, with_value
from lapsim.studies.schedules import OWN
from lapsim.studies.sharing import Sharing

if TYPE_CHECKING:
    from lapsim.studies.line import StudyLine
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
    schedules: tuple[str, str] = (OWN, OWN)  # whose schedule the minus and plus laps are on


@dataclass(frozen=True)
class SensitivityResult:
    """A sensitivity table and the lap it is taken about."""

    track: str
    vehicle: str
    lap_time: float  # [s] the car as it is, its fastest over the schedules shared
    line: str  # the line's name: "mincurv", "centerline", a file, "re-optimized by METHOD"
    rows: tuple[Sensitivity, ...]
    evaluations: list[dict[str, Any]] = field(default_factory=list)  # one per car
    own_schedule_lap_time: float = float("nan")  # [s] the car as it is on its own schedule
    schedule: str = OWN  # whose schedule the car as it is laps fastest on
    line_headline: str = ""  # "on the mincurv line", for headlines and titles
    gears: str = "driver"  # each car's own schedule: "driver" or "optimal"
    study_line: StudyLine | None = None  # the line driven (None: re-optimized for each car)
    laps: int = 0  # laps run, the shared schedules' included
    refused: int = 0  # schedules a car could not drive (lapsim.studies.schedules)
    rounds: int = 0  # rounds of sharing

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
            "schedule_minus": [r.schedules[0] for r in self.rows],
            "schedule_plus": [r.schedules[1] for r in self.rows],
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
    schedules: str = "faster",
    gears: str = "driver",
) -> SensitivityResult:
    """The lap-time sensitivity table of ``vehicle`` on ``track``.

    Parameters
    ----------
    steps : sequence of (Parameter, Step), optional
        What to vary and by how much (:func:`parse_steps`); default :data:`DEFAULT_STEPS`,
        less those the car has no value for (a lift area of zero on a car without aero is
        still varied: the step is absolute).
    line : optional
        The line every car drives (:func:`lapsim.studies.line.study_line`): default the
        minimum-curvature line of the car as it is; ``"centerline"`` the track's reference
        line; lambda per gate or x/y points; a :class:`~lapsim.studies.line.StudyLine`.
    reoptimize : str, optional
        A racing-line method (``"mincurv"``, ...): the line is optimized for each car instead.
    progress : callable, optional
        Called with a short text before each parameter.
    skip_invalid : bool, optional
        A step that makes an invalid car (a rev limit past the end of a torque table) gives a
        row without a figure, whose note says why, instead of an error. Default: only for the
        default set (a parameter asked for by name is an error).
    schedules : {"faster", "all", "own"}
        How the gear schedules are shared (:class:`~lapsim.studies.sharing.Sharing`'s mode),
        or ``"own"``: each car on its own schedule only.
    gears : {"driver", "optimal"}
        Each car's own schedule: the driver model's gears, or its least-time schedule
        (:func:`lapsim.simulate.gears.least_time_schedule`); shared as above either way.
    """
    from lapsim.errors import ConfigError
    from lapsim.studies.schedules import course, figures
    from lapsim.studies.sharing import check_mode

    check_mode(schedules)

    if skip_invalid is None:
        skip_invalid = steps is None
    if steps is None:
        steps = parse_steps([f"{p}={s}" for p, s in DEFAULT_STEPS])
    laps = course(
        track,
        vehicle,
        line,
        line_label=line_label,
        reoptimize=reoptimize,
        margin=margin,
        gears=gears,
    )
    # the cars: the car as it is, then each parameter's minus and plus car
    cars: list[Vehicle] = [vehicle]
    names = [BASE]
    cars_param = [""]  # the parameter each car changes
    evaluated: list[tuple[Parameter, Step, float, float, float, int] | None] = []
    skipped: dict[int, str] = {}
    for k, (param, step) in enumerate(steps):
        x = param.value(vehicle)
        if step.relative and x == 0.0:
            raise ConfigError(
                f"--param {param.path}={step.text}: {vehicle.name} has {param.path} = 0, so a "
                "relative step changes nothing; give an absolute step"
            )
        lo, hi = step.new_value(x, -1.0), step.new_value(x, 1.0)
        where = f"--param {param.path}={step.text}"
        try:
            pair = (with_value(vehicle, param, lo, where), with_value(vehicle, param, hi, where))
        except ConfigError as exc:
            if not skip_invalid:
                raise
            skipped[k] = str(exc)
            evaluated.append(None)
            continue
        evaluated.append((param, step, x, lo, hi, len(cars)))
        cars.extend(pair)
        names.extend([f"{param.path} {param.show(lo)}", f"{param.path} {param.show(hi)}"])
        cars_param.extend([param.path, param.path])
    # each car's own lap, then the schedules shared along the table's comparisons
    owns = [laps.own(vehicle, BASE)]
    for entry in evaluated:
        if entry is not None:
            param, step, m = entry[0], entry[1], entry[5]
            if progress is not None:
                progress(f"{param.path} {step.text}")
            owns += [laps.own(cars[m], names[m]), laps.own(cars[m + 1], names[m + 1])]
    neighbours: list[list[int]] = [[] for _ in cars]
    for entry in evaluated:
        if entry is not None:
            m = entry[5]  # the minus car; the plus car follows it
            neighbours[0] += [m, m + 1]
            neighbours[m].append(m + 1)
    if progress is not None:
        progress("shared gear schedules")
    if schedules == OWN:
        neighbours = [[] for _ in cars]
    drives = [figures(lap) for lap, _ in owns]
    shared = share(laps, cars, [s for _, s in owns], drives, neighbours, schedules)
    evaluations = [
        {
            "param": "" if k == 0 else cars_param[k],
            "value": "" if k == 0 else names[k][len(cars_param[k]) + 1 :],
            "lap_time_s": shared.drive(k).lap_time,
            "own_schedule_lap_time_s": figures(owns[k][0]).lap_time,
            "schedule": _winner_name(shared, k, names),
            "shifts": shared.drive(k).gear_changes,
        }
        for k in range(len(cars))
    ]
    rows = []
    t0 = shared.best(0)
    base_shifts = shared.drive(0).gear_changes
    for k, entry in enumerate(evaluated):
        if entry is None:
            param, step = steps[k]
            x = param.value(vehicle)
            lo, hi = step.new_value(x, -1.0), step.new_value(x, 1.0)
            rows.append(_not_evaluated(param, step, x, lo, hi, skipped[k]))
            continue
        param, step, x, lo, hi, m = entry
        t_lo, t_hi = shared.best(m), shared.best(m + 1)
        shifts = (shared.drive(m).gear_changes, base_shifts, shared.drive(m + 1).gear_changes)
        smooth, note = _smoothness(t_lo, t0, t_hi, shifts)
        winners = (_winner_name(shared, m, names), _winner_name(shared, m + 1, names))
        rows.append(_row(param, step, x, lo, hi, t_lo, t_hi, smooth, note, shifts, winners))
    return SensitivityResult(
        track=getattr(track, "name", ""),
        vehicle=vehicle.name,
        lap_time=t0,
        line=laps.label,
        rows=tuple(rows),
        evaluations=evaluations,
        own_schedule_lap_time=figures(owns[0][0]).lap_time,
        schedule=_winner_name(shared, 0, names),
        line_headline=laps.headline,
        gears=laps.gears,
        study_line=laps.line,
        laps=len(cars) + shared.laps,
        refused=shared.refused,
        rounds=shared.rounds,
    )


#: The name of the car as it is among the cars of a table.
BASE = "the car as it is"


def _winner_name(shared: Sharing, k: int, names: Sequence[str]) -> str:
    w = shared.winners[k]
    return OWN if w == k or shared.canon[w] == shared.canon[k] else names[w]


def share(laps, cars, schedules, drives, neighbours, mode) -> Sharing:
    """The rounds of :class:`lapsim.studies.sharing.Sharing` run here, one car after another
    (a table has a few dozen cars)."""
    from lapsim.studies.sharing import try_origins

    state = Sharing(schedules, drives, neighbours, mode="faster" if mode == OWN else mode)
    while state.pending:
        done = state.next_round()
        found = [
            try_origins(laps, cars[w.node], w, state.schedules, state.best(w.node))
            for w in done.work
        ]
        state.apply(done, found)
    return state


def _row(param, step, x, lo, hi, t_lo, t_hi, smooth, note, shifts, winners=(OWN, OWN)):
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
        schedules=winners,
    )


def _not_evaluated(param: Parameter, step: Step, x: float, lo: float, hi: float, why: str):
    nan = float("nan")
    return _row(
        param, step, x, lo, hi, nan, nan, False, f"not evaluated: {why}", (0, 0, 0), ("", "")
    )


def _smoothness(
    t_lo: float, t0: float, t_hi: float, shifts: tuple[int, int, int]
) -> tuple[bool, str]:
    """Whether the lap time is smooth across the three laps, and if not, why.

    Each lap is the fastest over the schedules shared, a minimum of lap times that each
    change smoothly with the car on their fixed schedule: the response has no jumps, only
    kinks where another schedule becomes the fastest (the gearbox's gears are discrete). The
    one-sided differences find the kinks; a different number of gear changes in the three
    laps is named as the likely cause."""
    back, ahead = t0 - t_lo, t_hi - t0
    big = max(abs(back), abs(ahead))
    if abs(ahead - back) <= max(SMOOTH_TOLERANCE * big, NOISE):
        return True, ""
    notes = [
        f"one-sided differences {back:+.4f} s and {ahead:+.4f} s disagree (a kink, not a slope)"
    ]
    if len(set(shifts)) > 1:
        notes.append(f"gear changes per lap {shifts[0]}/{shifts[1]}/{shifts[2]} (minus/base/plus)")
    return False, "; ".join(notes)
