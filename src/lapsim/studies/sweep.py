"""Design sweeps: the lap over a grid or a Latin hypercube of car parameters.

Each axis is a numeric car field by its dotted path (:mod:`lapsim.studies.parameters`) and a
range written ``START:STOP:STEP`` with units (``tire.pressure=17psi:35psi:1psi``; a scale
such as ``engine.power`` takes bare factors, ``0.9:1.1:0.05``). One axis gives its values,
two give every pair (a grid); with ``samples`` (required from three axes on) the points are a
Latin hypercube over the ranges (:class:`scipy.stats.qmc.LatinHypercube`, seeded, so a sweep
is the same every time).

The points run on the study engine (:mod:`lapsim.studies.engine`): in parallel on local
threads (the compiled lap simulation releases the GIL), or on a Dask cluster. A point that
fails (an invalid car, a lap that stalls, a worker that died under it) is a row with its
message and does not stop the others. Every point gives its lap time and the key figures of
its lap. A sweep can be resumed: the rows of the points already run are handed back
(``earlier``) and only the others run.

Every point drives one line, by default the minimum-curvature line of the car as it is
(:mod:`lapsim.studies.line`), and once every point has its lap on its own gear schedule, the
schedules are shared between neighbouring points in rounds until no lap improves
(:mod:`lapsim.studies.sweep_rounds`): a point's lap is the fastest it was driven, and its row
says on whose schedule.
"""

from __future__ import annotations

import contextlib
import math
import re
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.errors import ConfigError, LapsimError
from lapsim.studies.parameters import Parameter, parameter, with_values
from lapsim.studies.schedules import OWN
from lapsim.units import from_si, to_si

if TYPE_CHECKING:
    from lapsim.studies.schedules import Laps, Schedule
    from lapsim.vehicle.config import Vehicle
    from lapsim.vehicle.params import PackedVehicle

#: Most points of one sweep.
MAX_POINTS = 100_000
#: Most values along one axis of a grid.
MAX_AXIS_VALUES = 10_000
#: Most points' cars a sweep keeps for its rounds of schedule sharing (about 15 kB each):
#: more are built again when a round needs them.
CARS_KEPT = 4096
#: Most points' packed cars (:func:`lapsim.simulate.lap.packed`, with their limit envelope:
#: 0.08-0.22 MB and 2-5 ms of CPU each for the bundled cars) a sweep keeps for its rounds,
#: the least recently asked for dropped first. Packing each car again in every round that
#: drives it was 70 % of the 1000-point Monza sweep's CPU time (2821 packs, 1000 with all
#: kept; 1675 with 512 kept, as the own laps of all points come before the first round).
PACKS_KEPT = 1024

_RANGE = re.compile(r"^([^:]+):([^:]+):([^:]+)$")


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its values [SI] (a grid's), or its range (a hypercube's)."""

    param: Parameter
    start: float  # [SI]
    stop: float  # [SI]
    step: float  # [SI]
    text: str  # as written

    @property
    def values(self) -> np.ndarray:
        """``start``, ``start + step``, ... up to ``stop`` (within rounding). [SI]

        Each value is the one its displayed number gives (rounded to 12 significant digits in
        the display unit, then converted back): ``3500rpm:7000rpm:500rpm`` holds exactly the
        6000 rpm of a car file, not a value an ulp below it that the sum of the steps makes
        (which a check such as ``peak power speed <= rev limit`` would refuse)."""
        count = int(math.floor((self.stop - self.start) / self.step * (1 + 1e-12) + 1e-9)) + 1
        raw = self.start + self.step * np.arange(count)
        if self.param.composite:
            return np.array([float(f"{v:.12g}") for v in raw])
        p = self.param
        return np.array(
            [to_si(f"{self.shown(v):.12g} {p.display}", p.unit, where=p.path) for v in raw]
        )

    @property
    def column(self) -> str:
        """The column of ``sweep.csv``: the path and its display unit (``tire.pressure_psi``)."""
        unit = "x" if self.param.composite else self.param.display
        return f"{self.param.path}_{_unit_name(unit)}"

    def shown(self, value_si: float) -> float:
        """A value in the display unit of the column."""
        if self.param.composite:
            return value_si
        return from_si(value_si, self.param.display)


def _unit_name(unit: str) -> str:
    return re.sub(r"[^0-9A-Za-z]+", "_", unit.replace("/", "_per_").replace("^", "")).strip("_")


def parse_axis(item: str, where: str = "--param") -> Axis:
    """``PATH=START:STOP:STEP`` as an :class:`Axis`; errors name the item and say what was
    expected."""
    path, sep, spec = str(item).partition("=")
    path = path.strip()
    match = _RANGE.match(spec.strip()) if sep else None
    if not path or match is None:
        raise ConfigError(
            f"{where} {item!r}: expected PATH=START:STOP:STEP, e.g. tire.pressure=17psi:35psi:1psi"
        )
    p = parameter(path, where)
    unit = "1" if p.composite else p.unit
    start, stop, step = (
        to_si(part.strip(), unit, where=f"{where} {path}") for part in match.groups()
    )
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise ConfigError(f"{where} {item!r}: START, STOP and STEP must be finite")
    if not stop > start:
        raise ConfigError(f"{where} {item!r}: STOP must be above START")
    if not step > 0:
        raise ConfigError(f"{where} {item!r}: STEP must be above 0")
    axis = Axis(p, start, stop, step, spec.strip())
    count = (stop - start) / step + 1
    if count > MAX_AXIS_VALUES:
        raise ConfigError(
            f"{where} {item!r}: {count:.0f} values, more than the {MAX_AXIS_VALUES} of one axis"
        )
    return axis


def plan(axes: Sequence[Axis], samples: int | None = None, seed: int = 0) -> list[list[float]]:
    """The points of a sweep: one value per axis each [SI]. A grid of one or two axes, or
    ``samples`` points of a Latin hypercube over their ranges."""
    if not axes:
        raise ConfigError("give at least one --param PATH=START:STOP:STEP")
    paths = [a.param.path for a in axes]
    repeated = sorted({p for p in paths if paths.count(p) > 1})
    if repeated:
        raise ConfigError(f"--param {repeated[0]}: given twice")
    if samples is None:
        if len(axes) > 2:
            raise ConfigError(
                f"{len(axes)} parameters: a full grid is given for one or two; for more, give "
                "--samples N (a Latin hypercube)"
            )
        grids = np.meshgrid(*[a.values for a in axes], indexing="ij")
        points = np.column_stack([g.ravel() for g in grids])
    else:
        if not 1 <= samples <= MAX_POINTS:
            raise ConfigError(f"--samples {samples}: expected 1 to {MAX_POINTS}")
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(axes), seed=seed).random(samples)
        lo = np.array([a.start for a in axes])
        hi = np.array([a.stop for a in axes])
        points = lo + unit * (hi - lo)
    if len(points) > MAX_POINTS:
        raise ConfigError(f"{len(points)} points, more than the {MAX_POINTS} of one sweep")
    return points.tolist()


#: The figures of each row after the point and its values (``sweep.csv``'s columns).
ROW_FIGURES = (
    "lap_time_s",
    "own_schedule_lap_time_s",
    "schedule",
    "top_speed_mps",
    "min_speed_mps",
    "gear_changes",
    "status",
    "message",
)
#: What a row keeps beyond :data:`ROW_FIGURES` (in the sweep's state, not in ``sweep.csv``):
#: the point's own schedule as runs (:func:`lapsim.studies.schedules.encode`), and with
#: lines re-optimized for each point its line (lambda per gate).
ROW_STATE = ("gears", "lambda")


@dataclass
class SweepResult:
    """Every point run, in the order of the plan (``None`` where a point did not run)."""

    axes: list[Axis]
    rows: list[dict[str, Any] | None]
    baseline_lap_time: float  # [s] the car as it is
    status: str  # "complete" or "interrupted"
    design: str = "grid"  # or "latin hypercube"
    message: str = ""  # why an interrupted sweep ended, when not by a stop request
    line: str = ""  # the line's name (lapsim.studies.schedules.Laps.label)
    line_headline: str = ""  # "on the mincurv line"
    sharing: dict[str, Any] = field(default_factory=dict)  # see run_sweep
    gears: str = "driver"  # each point's own schedule: "driver" or "optimal"

    @property
    def done(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r is not None]

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.done if r["status"] != "ok"]

    def best(self) -> dict[str, Any] | None:
        ok = [r for r in self.done if r["status"] == "ok"]
        return min(ok, key=lambda r: r["lap_time_s"]) if ok else None

    def table(self) -> dict[str, list[Any]]:
        """The columns of ``sweep.csv`` (the points run, in the order of the plan)."""
        rows = self.done
        columns: dict[str, list[Any]] = {"point": [r["point"] for r in rows]}
        for a in self.axes:
            columns[a.column] = [r[a.column] for r in rows]
        for key in ROW_FIGURES:
            columns[key] = [r[key] for r in rows]
        return columns

    def sensitivities(self) -> list[dict[str, Any]]:
        """Per axis, the slope of a linear least-squares fit of the lap time over every
        successful point [s per display unit], and its value over the whole range [s]."""
        ok = [r for r in self.done if r["status"] == "ok"]
        out: list[dict[str, Any]] = []
        if len(ok) < len(self.axes) + 1:
            return out
        x = np.array([[r[a.column] for a in self.axes] for r in ok], dtype=float)
        y = np.array([r["lap_time_s"] for r in ok])
        a = np.column_stack([np.ones(len(ok)), x])
        coef, _, rank, _ = np.linalg.lstsq(a, y, rcond=None)
        if rank < a.shape[1]:
            return out
        for k, axis in enumerate(self.axes):
            span = axis.shown(axis.stop) - axis.shown(axis.start)
            out.append(
                {
                    "param": axis.param.path,
                    "unit": "x" if axis.param.composite else axis.param.display,
                    "slope_s_per_unit": float(coef[k + 1]),
                    "over_range_s": float(coef[k + 1] * span),
                }
            )
        return out


@dataclass(frozen=True, eq=False)
class PointTask:
    """One point of a sweep as a task of :func:`lapsim.studies.engine.run_tasks`:
    ``task(index)`` is the row of point ``index``, its lap on its own schedule. A plain
    object, so that it pickles (with its track, line and car) for Dask workers in other
    processes; the cars it builds are kept for the rounds that share the schedules (not
    pickled)."""

    laps: Laps
    vehicle: Vehicle
    axes: tuple[Axis, ...]
    points: tuple[tuple[float, ...], ...]  # [SI]
    cars: dict[int, Vehicle] = field(default_factory=dict, repr=False)
    packs: OrderedDict[int, PackedVehicle] = field(default_factory=OrderedDict, repr=False)
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["cars"], state["packs"] = {}, OrderedDict()
        del state["lock"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, lock=threading.Lock())

    def car(self, index: int) -> Vehicle:
        """The car of point ``index`` (validated; an invalid one raises ConfigError), kept
        for the rounds (at most :data:`CARS_KEPT`, the oldest dropped first)."""
        car = self.cars.get(index)
        if car is None:
            changes = list(zip([a.param for a in self.axes], self.points[index], strict=True))
            car = with_values(self.vehicle, changes)
            if len(self.cars) >= CARS_KEPT:
                # another thread may drop the same one: then that is done already
                with contextlib.suppress(KeyError, RuntimeError, StopIteration):
                    del self.cars[next(iter(self.cars))]
            self.cars[index] = car
        return car

    def packed(self, index: int) -> PackedVehicle:
        """The packed car of point ``index``, kept for the rounds (at most
        :data:`PACKS_KEPT`, the least recently asked for dropped first)."""
        from lapsim.simulate.lap import packed

        with self.lock:
            pv = self.packs.get(index)
            if pv is not None:
                self.packs.move_to_end(index)
                return pv
        pv = packed(self.car(index))  # outside the lock: other threads pack theirs meanwhile
        with self.lock:
            self.packs[index] = pv
            while len(self.packs) > PACKS_KEPT:
                self.packs.popitem(last=False)
        return pv

    def _head(self, index: int) -> dict[str, Any]:
        row: dict[str, Any] = {"point": index + 1}
        for a, v in zip(self.axes, self.points[index], strict=True):
            row[a.column] = a.shown(v)
        return row

    def __call__(self, index: int) -> dict[str, Any]:
        from lapsim.studies.schedules import encode, figures

        row = self._head(index)
        try:
            self.packed(index)  # kept for the rounds; the own lap finds it in packed's cache
            lap, schedule = self.laps.own(self.car(index), f"point {index + 1}")
            d = figures(lap)
            row.update(
                lap_time_s=d.lap_time,
                own_schedule_lap_time_s=d.lap_time,
                schedule=OWN,
                top_speed_mps=d.top_speed,
                min_speed_mps=d.min_speed,
                gear_changes=d.gear_changes,
                status="ok",
                message="",
                gears=encode(schedule.gears),
                **{"lambda": _lambda_of(self.laps, schedule)},
            )
        except Exception as exc:  # a failed point is a row, not the end of the sweep
            text = str(exc) if isinstance(exc, LapsimError) else f"{type(exc).__name__}: {exc}"
            row.update(failed_row(text.splitlines()[0] if text else type(exc).__name__))
        return row

    def lost(self, index: int, message: str) -> dict[str, Any]:
        """The row of a point lost with the worker that ran it (a failed point)."""
        row = self._head(index)
        row.update(failed_row(message))
        return row


def _lambda_of(laps: Laps, schedule: Schedule) -> list[float] | None:
    """The line of a point's own lap as lambda per gate, where each point has its own."""
    if laps.reoptimize is None or schedule.lam is None:
        return None
    return [float(x) for x in schedule.lam]


def failed_row(message: str) -> dict[str, Any]:
    """The figures of a failed point."""
    nan = float("nan")
    return {
        "lap_time_s": nan,
        "own_schedule_lap_time_s": nan,
        "schedule": "",
        "top_speed_mps": nan,
        "min_speed_mps": nan,
        "gear_changes": 0,
        "status": "failed",
        "message": message,
        "gears": [],
        "lambda": None,
    }


def run_sweep(
    track: Any,
    vehicle: Vehicle,
    axes: Sequence[Axis],
    points: Sequence[Sequence[float]],
    *,
    line: Any = None,
    line_label: str | None = None,
    reoptimize: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    design: str = "grid",
    progress: Callable[[int, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
    earlier: Mapping[int, dict[str, Any]] | None = None,
    on_row: Callable[[int, dict[str, Any]], None] | None = None,
    shared: Mapping[str, Any] | None = None,
    on_round: Callable[[dict[str, Any], dict[int, dict[str, Any]]], None] | None = None,
    schedules: str = "faster",
    gears: str = "driver",
) -> SweepResult:
    """Run every point of ``points`` (one value per axis each [SI]) on ``track``.

    ``line`` is the line every point drives (:func:`lapsim.studies.line.study_line`; default
    the minimum-curvature line of the car as it is), or ``reoptimize`` a method that
    optimizes one for each point. ``design`` says how the points were made (:func:`plan`:
    ``"grid"`` or ``"latin hypercube"``). The points run on the engine
    (:func:`lapsim.studies.engine.run_tasks`): ``workers`` local threads (default the
    machine's cores), or the Dask cluster at ``scheduler``; ``progress(done, total)`` after
    each point (and each lap of a round); ``stop()`` asked as points end: ``True`` lets the
    running points finish and starts no more ("interrupted"). ``earlier`` holds the rows of
    points already run (by index, from an interrupted run of the same plan): they are kept
    and not run again. ``on_row(index, row)`` is called as each new row arrives (to save it).

    Then the points' gear schedules are shared between neighbours
    (:mod:`lapsim.studies.sweep_rounds`) in rounds until no lap improves: ``schedules`` is
    the :class:`~lapsim.studies.sharing.Sharing` mode (``"faster"``, default, or ``"all"``),
    or ``"own"`` for none (each point on its own schedule only);
    ``shared`` is the rounds' progress of an interrupted run, ``on_round(progress, rows)``
    is called after each whole round with the rows it changed. :attr:`SweepResult.sharing`
    says how many rounds and laps it took. ``gears``: each point's own schedule, the driver
    model's gears (``"driver"``) or its least-time schedule (``"optimal"``).

    A point lost with its Dask worker is a failed row saying so; a cluster lost altogether
    ends the sweep as interrupted, with :attr:`SweepResult.message` saying why.
    """
    from lapsim.studies.engine import ClusterLost, run_tasks
    from lapsim.studies.schedules import course
    from lapsim.studies.sharing import check_mode
    from lapsim.studies.sweep_rounds import neighbours, share_rounds

    check_mode(schedules)
    laps = course(track, vehicle, line, line_label=line_label, reoptimize=reoptimize, gears=gears)
    task = PointTask(laps, vehicle, tuple(axes), tuple(tuple(float(v) for v in p) for p in points))
    baseline = laps.own(vehicle, "the car as it is")[0].lap_time
    kept = dict(earlier or {})
    message = ""
    try:
        rows, status = run_tasks(
            task,
            len(task.points),
            workers=workers,
            scheduler=scheduler,
            progress=progress,
            stop=stop,
            on_result=on_row,
            skip=kept.keys(),
            on_lost=task.lost,
        )
    except ClusterLost as exc:
        rows, status, message = list(exc.results), "interrupted", str(exc)
    for index, row in kept.items():
        rows[index] = row
    sharing: dict[str, Any] = {}
    if schedules != OWN and status == "complete":
        graph = neighbours(design, axes, task.points)
        status, message, sharing = share_rounds(
            task,
            rows,
            graph,
            None if shared is None else dict(shared),
            workers=workers,
            scheduler=scheduler,
            progress=progress,
            stop=stop,
            on_round=on_round,
            mode=schedules,
        )
        ok = sum(1 for r in rows if r is not None and r["status"] == "ok")
        sharing["points_on_other_schedules"] = sum(
            1 for r in rows if r is not None and r["status"] == "ok" and r["schedule"] != OWN
        )
        sharing["laps_per_point"] = (ok + sharing["laps"]) / ok if ok else 0.0
    return SweepResult(
        list(axes),
        rows,
        float(baseline),
        status,
        design,
        message,
        laps.label,
        laps.headline,
        sharing,
        laps.gears,
    )
