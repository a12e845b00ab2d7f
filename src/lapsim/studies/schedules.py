"""Gear schedules shared between the cars a study compares, so that a more capable car is
never slower than the car it is compared with.

The driver model's gear choice (:func:`lapsim.simulate.driving.choose_gear`) is a heuristic:
a small change of the car can move a shift or make one appear, and the lap time jumps. Driven
on a *fixed* schedule, the lap is monotone in the car's capability (more power, less mass,
more grip, a higher rev limit, a quicker shift: never slower,
``tests/regression/test_monotone_fixed_schedule.py``). So wherever a study compares cars,
each car is driven on its own schedule (its lap as the driver model drives it, the lap
simulation's gears, :attr:`LapResult.gear`) and on the schedules of the cars it is compared
with, and the fastest of those laps counts:

- in a sensitivity table, the car as it is and the cars one step either side of it
  (:mod:`lapsim.studies.sharing`: repeated until no lap improves);
- in a sweep, each point's neighbours along every axis, or its nearest points in a Latin
  hypercube (the same);
- in a setup study (tyre pressure, springs, gearing), each candidate and the car as it is.

If car A is more capable than car B and A is driven on B's schedule among others, then A's
fastest lap is at most its lap on B's schedule, which is at most B's lap on it: A is not
slower. Which schedule won is recorded for every car (``"own"``, or whose it was).

What driving another car's schedule means: the car is in the schedule's gear at each point
of the line (a shift towards it begins where the gear differs, one gear at a time, lasting
this car's shift time), with this car's engine, rev limit, throttle lag and grip. Where the
schedule holds a gear longer than this car's rev limit allows, the car waits on its limiter
(as a driver who shifts late does). A schedule this car cannot drive is refused, not driven,
and counted (:attr:`Shared.refused`): one that names a gear the car does not have, one whose
down-shift would take this car's engine past its rev limit (a gear too low for the speed: no
driver engages it), one on which the car stalls or the flying lap does not repeat.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
    from lapsim.studies.line import StudyLine
    from lapsim.track.path import Path
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle
    from lapsim.vehicle.params import PackedVehicle

#: The label of a car's own schedule in the tables.
OWN = "own"


class Drive(NamedTuple):
    """The figures of a lap: what a study's tables need of it."""

    lap_time: float  # [s]
    top_speed: float  # [m s^-1]
    min_speed: float  # [m s^-1]
    gear_changes: int  # [-]


def gear_changes(gears: np.ndarray) -> int:
    """Gear changes along a lap (point to point, as the lap's tables count them). [-]"""
    return int(np.count_nonzero(np.diff(gears)))


def figures(lap: LapResult) -> Drive:
    """A lap's :class:`Drive`."""
    return Drive(
        float(lap.lap_time),
        float(np.max(lap.speed)),
        float(np.min(lap.speed)),
        gear_changes(lap.gear),
    )


@dataclass(frozen=True, eq=False)
class Schedule:
    """A car's own gear schedule, to be driven by the cars it is compared with.

    ``gears`` is one gear per point of the line (1 = first); ``origin`` names the car it is
    the schedule of (``"the car as it is"``, ``"point 12"``); ``path`` is the line it was
    driven on where every car drives a line of its own (``--reoptimize-line``), else None
    (the study's one line), and ``lam`` that line as lambda per gate."""

    gears: np.ndarray  # [-] int8, read-only
    origin: str
    path: Path | None = None
    lam: np.ndarray | None = None  # [-]
    lap_time: float = float("nan")  # [s] its car's lap on it

    @classmethod
    def of(cls, lap: LapResult, origin: str, path=None, lam=None) -> Schedule:
        gears = np.array(lap.gear, dtype=np.int8)
        gears.setflags(write=False)
        return cls(gears, origin, path, lam, float(lap.lap_time))

    def same_as(self, other: Schedule) -> bool:
        """Whether driving this schedule is driving ``other`` (the same gears on the same
        line): a car gets the same lap from both."""
        return self.path is other.path and np.array_equal(self.gears, other.gears)


def drive(
    path: Path, vehicle: Vehicle, gears: np.ndarray, packed_car: PackedVehicle | None = None
) -> Drive | None:
    """The lap of ``vehicle`` along ``path`` in ``gears`` (1 = first, one per point), straight
    from the kernel (no result table built); None where the car cannot drive the schedule
    (see the module's text). ``packed_car``: ``vehicle`` packed, where the caller keeps it
    (else :func:`lapsim.simulate.lap.packed`'s cache)."""
    from lapsim.simulate import kernel
    from lapsim.simulate.codes import Status
    from lapsim.simulate.lap import kernel_arrays, packed
    from lapsim.vehicle.powertrain import past_rev_limit

    n_gears = len(vehicle.transmission.gear_ratios)
    if gears.shape != (path.x.shape[0],) or int(gears.max()) > n_gears or int(gears.min()) < 1:
        return None
    car = packed(vehicle) if packed_car is None else packed_car
    curvature, seg = kernel_arrays(path)
    out = kernel.simulate(car, curvature, seg, bool(path.closed), gears.astype(np.int64) - 1)
    if out.status != Status.OK:
        return None
    tr = out.trace
    if past_rev_limit(car.params, float(np.max(tr["engine_speed"]))):
        return None
    return Drive(
        float(np.cumsum(tr["dt"])[-1]),  # summed in order, as the lap's result sums it
        float(np.max(tr["speed"])),
        float(np.min(tr["speed"])),
        gear_changes(tr["gear"]),
    )


@dataclass(frozen=True, eq=False)
class Laps:
    """How a study's laps are driven: on its one line (``line``), or each car on a line
    optimized for it (``reoptimize``, a method; then a shared schedule is driven with the
    line it came with). Picklable, for Dask workers."""

    where: Any  # Track or Path
    line: StudyLine | None = None  # None with reoptimize
    reoptimize: str | None = None
    margin: float | None = None
    gears: str = "driver"  # each car's own schedule: "driver" or "optimal" (GEARS)

    @property
    def name(self) -> str:
        return str(getattr(self.where, "name", ""))

    @property
    def label(self) -> str:
        """The line's name in ``summary.json``: ``"mincurv"``, ``"re-optimized by gates"``."""
        if self.reoptimize is not None:
            return f"re-optimized by {self.reoptimize}"
        assert self.line is not None
        return self.line.name

    @property
    def headline(self) -> str:
        """``"on the mincurv line"``, ``"on lines re-optimized by gates for each car"``."""
        if self.reoptimize is not None:
            return f"on lines re-optimized by {self.reoptimize} for each car"
        assert self.line is not None
        return self.line.headline

    @property
    def gears_headline(self) -> str:
        """What a headline says of the gears: :func:`gears_words` of :attr:`gears`."""
        return gears_words(self.gears)

    def own(self, car: Vehicle, origin: str) -> tuple[LapResult, Schedule]:
        """The car's own lap (its line; the driver model's gears, or with ``gears``
        "optimal" its least-time schedule, :func:`lapsim.simulate.gears.
        least_time_schedule`) and its schedule."""
        from lapsim.simulate.lap import simulate_lap

        if self.reoptimize is not None:
            from lapsim.optimize.api import optimize_line

            result = optimize_line(self.where, car, self.reoptimize, margin=self.margin)
            lap = result.lap
            if self.gears != "driver":  # the method's line, on the car's own least-time gears
                lap = simulate_lap(result.path, car, name=self.name, gears=self.gears)
            return lap, Schedule.of(lap, origin, result.path, result.lam)
        from lapsim.track.track import Track

        assert self.line is not None
        if isinstance(self.where, Track):  # the car must fit between the boundaries, as
            from lapsim.track.clearance import lateral_limits  # simulate_lap checks it

            lateral_limits(self.where, car, margin=0.0)
        lap = simulate_lap(self.line.path, car, name=self.name, gears=self.gears)
        return lap, Schedule.of(lap, origin)

    def on(
        self, car: Vehicle, schedule: Schedule, packed: PackedVehicle | None = None
    ) -> Drive | None:
        """The car's lap on ``schedule`` (and its line), or None if it cannot drive it;
        ``packed``: the car packed, where the caller keeps it."""
        return drive(self._path(schedule), car, np.asarray(schedule.gears), packed)

    def lap(self, car: Vehicle, schedule: Schedule) -> LapResult:
        """The whole lap of the car on ``schedule`` (for its tables and plots)."""
        from lapsim.simulate.lap import simulate_lap

        return simulate_lap(self._path(schedule), car, name=self.name, gears=schedule.gears)

    def _path(self, schedule: Schedule) -> Path:
        if schedule.path is not None:
            return schedule.path
        assert self.line is not None
        return self.line.path


def course(
    where: Track | Path,
    vehicle: Vehicle,
    line: Any = None,
    *,
    line_label: str | None = None,
    reoptimize: str | None = None,
    margin: float | None = None,
    gears: str = "driver",
) -> Laps:
    """The :class:`Laps` of a study: its line resolved once (:func:`lapsim.studies.line.
    study_line`; default the baseline car's minimum-curvature line), or ``reoptimize``;
    each car's own schedule ``gears`` (:data:`GEARS`: ``"driver"``, the driver model's, or
    ``"optimal"``, its least-time schedule)."""
    from lapsim.errors import ConfigError
    from lapsim.studies.line import study_line

    check_gears(gears)
    if reoptimize is not None:
        from lapsim.optimize.methods import METHOD_NAMES

        if reoptimize not in METHOD_NAMES:
            raise ConfigError(
                f"reoptimize {reoptimize!r}: expected one of {', '.join(METHOD_NAMES)}"
            )
        if line is not None:
            raise ConfigError(
                "a fixed line and a line re-optimized for each car exclude each other"
            )
        return Laps(where, None, reoptimize, margin, gears)
    line = study_line(where, vehicle, line, line_label=line_label, margin=margin)
    return Laps(where, line, gears=gears)


#: The own schedules a study's cars can be driven on (the command line's ``--gears``,
#: lapsim.cli.options.GEAR_SCHEDULES): the driver model's gears, or each car's least-time
#: schedule of the exact dynamic programme.
GEARS = ("driver", "optimal")


def check_gears(gears: Any, known: tuple[str, ...] = GEARS) -> str:
    """``gears``, one of ``known``; else a ConfigError naming it."""
    if not isinstance(gears, str) or gears not in known:
        from lapsim.errors import ConfigError

        raise ConfigError(f"gears must be one of {', '.join(known)}, got {gears!r}")
    return gears


def gears_words(gears: str) -> str:
    """What a headline or a plot title says of the gears driven: ``"(optimal gears)"``."""
    return f"({gears} gears)"


def driven_gears(result: Any) -> str | None:
    """The own schedule a study's ``result`` drove its cars on (:data:`GEARS`, or the gearing
    study's ``"heuristic"``): its ``gears``, or a shift study's ``baseline_gears`` (its
    ``gears`` is the schedule it found); None for a result that names none."""
    gears = getattr(result, "baseline_gears", None) or getattr(result, "gears", None)
    return gears if isinstance(gears, str) else None


@dataclass(frozen=True)
class Shared:
    """A car's fastest lap over the schedules it was driven on."""

    drive: Drive  # the fastest lap's figures
    own: Drive  # its lap on its own schedule
    schedule: str  # which schedule won: OWN, or the origin of another car's
    winner: Schedule  # that schedule
    laps: int  # laps run, its own included
    refused: int  # schedules it could not drive

    @property
    def lap_time(self) -> float:
        return self.drive.lap_time

    def fields(self) -> dict[str, Any]:
        """The entries of a table row: ``lap_time_s``, ``own_schedule_lap_time_s``,
        ``schedule``."""
        return {
            "lap_time_s": self.drive.lap_time,
            "own_schedule_lap_time_s": self.own.lap_time,
            "schedule": self.schedule,
        }


def fastest(
    laps: Laps,
    car: Vehicle,
    others: list[Schedule],
    own: tuple[LapResult, Schedule] | None = None,
    origin: str = OWN,
    mode: str = "faster",
) -> tuple[Shared, LapResult | None]:
    """The car's fastest lap over its own schedule and ``others`` (in their order; a later
    one counts only if strictly faster). With ``mode`` ``"faster"`` (default) a schedule is
    driven only if its own car lapped it faster than this car's best so far (see
    :mod:`lapsim.studies.sharing`); ``"all"``: every one; ``"own"``: none. ``own`` is the
    car's own lap and schedule if already run. Returns the :class:`Shared` record and the
    car's own lap if its own schedule won (None otherwise: :meth:`Laps.lap` gives the
    winner's whole lap)."""
    own_lap, mine = own if own is not None else laps.own(car, origin)
    best = own_drive = figures(own_lap)
    winner, name = mine, OWN
    ran = refused = 0
    tried = [mine]
    for schedule in others:
        if mode == OWN or any(schedule.same_as(t) for t in tried):
            continue
        if mode != "all" and not schedule.lap_time < best.lap_time:
            continue
        tried.append(schedule)
        ran += 1
        found = laps.on(car, schedule)
        if found is None:
            refused += 1
            continue
        if found.lap_time < best.lap_time:
            best, winner, name = found, schedule, schedule.origin
    shared = Shared(best, own_drive, name, winner, 1 + ran, refused)
    return shared, (own_lap if name == OWN else None)


#: The name of the car as it is, whose schedule a setup study's candidates share.
BASELINE = "the car as it is"


@dataclass(frozen=True, eq=False)
class Against:
    """A setup study's laps: each candidate car on its own schedule and on the schedule of
    the car as it is (``baseline``), the fastest counting (:func:`fastest` with ``mode``).
    Picklable, for Dask workers."""

    laps: Laps
    baseline: Schedule
    mode: str = "faster"

    def shared(self, car: Vehicle, own: tuple[LapResult, Schedule] | None = None):
        """``fastest(...)`` of ``car`` against the car as it is."""
        return fastest(self.laps, car, [self.baseline], own, mode=self.mode)

    def timed(self, car: Vehicle) -> Timed:
        """The car's fastest lap time and whose schedule it is on."""
        shared, _ = self.shared(car)
        return Timed(shared.lap_time, shared.schedule)

    def lap(self, car: Vehicle, own: tuple[LapResult, Schedule] | None = None):
        """The car's fastest whole lap and whose schedule it is on: ``(LapResult, name)``."""
        shared, lap = self.shared(car, own)
        if lap is None:
            lap = self.laps.lap(car, shared.winner)
        return lap, shared.schedule


class Timed(NamedTuple):
    """A lap time and whose schedule it is on (:data:`OWN` or the other car's name)."""

    lap_time: float  # [s]
    schedule: str


def against(
    where: Track | Path,
    vehicle: Vehicle,
    line: Any = None,
    *,
    line_label: str | None = None,
    mode: str = "faster",
    gears: str = "driver",
) -> tuple[Against, LapResult]:
    """A setup study's :class:`Against` (its line resolved once, :func:`course`; each car's
    own schedule ``gears``) and the lap of the car as it is on its own schedule."""
    from lapsim.studies.sharing import check_mode

    check_mode(mode)
    laps = course(where, vehicle, line, line_label=line_label, gears=gears)
    lap, schedule = laps.own(vehicle, BASELINE)
    return Against(laps, schedule, mode), lap


__all__ = [
    "BASELINE",
    "GEARS",
    "OWN",
    "Against",
    "Drive",
    "Laps",
    "Schedule",
    "Shared",
    "Timed",
    "against",
    "check_gears",
    "course",
    "decode",
    "drive",
    "driven_gears",
    "encode",
    "fastest",
    "figures",
    "gear_changes",
    "gears_words",
]


def encode(gears: np.ndarray) -> list[list[int]]:
    """A schedule as its runs, ``[[first point, gear], ...]`` (to save it compactly)."""
    g = np.asarray(gears)
    if g.size == 0:
        return []
    starts = np.concatenate([[0], np.flatnonzero(np.diff(g)) + 1])
    return np.column_stack([starts, g[starts]]).astype(int).tolist()


def decode(runs: list[list[int]], n: int) -> np.ndarray:
    """The schedule of :func:`encode`'s runs over ``n`` points (int8, read-only)."""
    gears = np.zeros(n, dtype=np.int8)
    for k, (start, gear) in enumerate(runs):
        end = runs[k + 1][0] if k + 1 < len(runs) else n
        gears[int(start) : int(end)] = int(gear)
    gears.setflags(write=False)
    return gears
