"""Design sweeps: the lap over a grid or a Latin hypercube of car parameters.

Each axis is a numeric car field by its dotted path (:mod:`lapsim.studies.parameters`) and a
range written ``START:STOP:STEP`` with units (``tire.pressure=17psi:35psi:1psi``; a scale
such as ``engine.power`` takes bare factors, ``0.9:1.1:0.05``). One axis gives its values,
two give every pair (a grid); with ``samples`` (required from three axes on) the points are a
Latin hypercube over the ranges (:class:`scipy.stats.qmc.LatinHypercube`, seeded, so a sweep
is the same every time).

The points run in parallel on threads (the compiled lap simulation releases the GIL); a point
that fails (an invalid car, a lap that stalls) is a row with its message and does not stop the
others. Every point gives its lap time and the key figures of its lap.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.errors import ConfigError, LapsimError
from lapsim.studies.parameters import Parameter, parameter, with_values
from lapsim.units import from_si, to_si

if TYPE_CHECKING:
    from lapsim.vehicle.config import Vehicle

#: Most points of one sweep.
MAX_POINTS = 100_000
#: Most values along one axis of a grid.
MAX_AXIS_VALUES = 10_000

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
        """``start``, ``start + step``, ... up to ``stop`` (within rounding). [SI]"""
        count = int(math.floor((self.stop - self.start) / self.step * (1 + 1e-12) + 1e-9)) + 1
        return self.start + self.step * np.arange(count)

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


@dataclass
class SweepResult:
    """Every point run, in the order of the plan (``None`` where a point did not run)."""

    axes: list[Axis]
    rows: list[dict[str, Any] | None]
    baseline_lap_time: float  # [s] the car as it is
    status: str  # "complete" or "interrupted"
    design: str = "grid"  # or "latin hypercube"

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
        for key in ("lap_time_s", "top_speed_mps", "min_speed_mps", "gear_changes", "status"):
            columns[key] = [r[key] for r in rows]
        columns["message"] = [r["message"] for r in rows]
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
    design: str = "grid",
    progress: Callable[[int, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> SweepResult:
    """Run every point of ``points`` (one value per axis each [SI]) on ``track``.

    ``design`` says how the points were made (:func:`plan`: ``"grid"`` or ``"latin
    hypercube"``). ``workers`` threads (default the machine's cores); ``progress(done,
    total)`` after each point; ``stop()`` asked as points end: ``True`` lets the running
    points finish and starts no more ("interrupted").
    """
    from lapsim.simulate.lap import simulate_lap

    axes = list(axes)
    n_workers = max(1, workers if workers is not None else (os.cpu_count() or 1))

    def lap_of(car: Vehicle):
        if reoptimize is not None:
            from lapsim.optimize.api import optimize_line

            return optimize_line(track, car, reoptimize).lap
        return simulate_lap(track, car, line=line, line_label=line_label)

    def one(index: int) -> dict[str, Any]:
        values = points[index]
        row: dict[str, Any] = {"point": index + 1}
        for a, v in zip(axes, values, strict=True):
            row[a.column] = a.shown(v)
        try:
            car = with_values(vehicle, list(zip([a.param for a in axes], values, strict=True)))
            lap = lap_of(car)
            row.update(
                lap_time_s=float(lap.lap_time),
                top_speed_mps=float(np.max(lap.speed)),
                min_speed_mps=float(np.min(lap.speed)),
                gear_changes=int(np.count_nonzero(np.diff(lap.gear))),
                status="ok",
                message="",
            )
        except Exception as exc:  # a failed point is a row, not the end of the sweep
            text = str(exc) if isinstance(exc, LapsimError) else f"{type(exc).__name__}: {exc}"
            row.update(
                lap_time_s=float("nan"),
                top_speed_mps=float("nan"),
                min_speed_mps=float("nan"),
                gear_changes=0,
                status="failed",
                message=text.splitlines()[0] if text else type(exc).__name__,
            )
        return row

    baseline = lap_of(vehicle).lap_time
    rows: list[dict[str, Any] | None] = [None] * len(points)
    status = "complete"
    finished = 0
    with ThreadPoolExecutor(max_workers=n_workers) as pool:
        pending: dict[Future, int] = {}
        queue = iter(range(len(points)))
        for index in queue:
            pending[pool.submit(one, index)] = index
            if len(pending) >= 2 * n_workers:
                break
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                rows[pending.pop(fut)] = fut.result()
                finished += 1
                if progress is not None:
                    progress(finished, len(points))
            if stop is not None and stop():
                status = "interrupted"
                continue  # let the running points end, start no more
            for index in queue:
                pending[pool.submit(one, index)] = index
                if len(pending) >= 2 * n_workers:
                    break
    if status == "complete" and finished < len(points):
        status = "interrupted"
    return SweepResult(axes, rows, float(baseline), status, design)
