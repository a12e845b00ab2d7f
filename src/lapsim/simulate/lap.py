"""The public entry point of the lap simulation: :func:`simulate_lap`."""

from __future__ import annotations

import warnings
from itertools import pairwise
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.errors import ConvergenceWarning, SimulationError, TrackError

if TYPE_CHECKING:
    from lapsim.simulate.drivability import DriverLimits
    from lapsim.simulate.result import LapResult
    from lapsim.track.path import Path
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle
    from lapsim.vehicle.params import PackedVehicle

_PACK_CACHE: dict[int, tuple[Any, PackedVehicle]] = {}

#: Most sectors a lap may be split into (and never more than the line has points). [-]
MAX_SECTORS = 1000


def packed(vehicle: Vehicle) -> PackedVehicle:
    """The :class:`~lapsim.vehicle.params.PackedVehicle` of a vehicle, cached per (immutable)
    vehicle object."""
    from lapsim.vehicle.params import pack_vehicle

    hit = _PACK_CACHE.get(id(vehicle))
    if hit is not None and hit[0] is vehicle:
        return hit[1]
    pv = pack_vehicle(vehicle)
    if len(_PACK_CACHE) > 32:
        _PACK_CACHE.clear()
    _PACK_CACHE[id(vehicle)] = (vehicle, pv)
    return pv


def _resolve_path(
    where: Track | Path, line: Any, line_label: str | None = None
) -> tuple[Path, str]:
    from lapsim.track.track import Track

    if isinstance(where, Track):
        name = where.name
        if line is None:
            return where.centerline, name
        try:
            arr = np.asarray(line, dtype=float)
        except (TypeError, ValueError):
            raise SimulationError(f"{name}: line must be an array of numbers") from None
        if arr.ndim == 1:
            return where.line(arr), name
        if arr.ndim == 2 and arr.shape[1] == 2:
            return _xy_line(where, arr, line_label), name
        raise SimulationError(
            f"{name}: line must be one lambda per gate ({len(where.x)} values) or an (n, 2) "
            f"array of x/y points, got an array of shape {arr.shape}"
        )
    if line is not None:
        raise SimulationError("a line can only be given together with a Track, not a Path")
    return where, ""


def _xy_line(track: Track, points: np.ndarray, line_label: str | None = None) -> Path:
    """The line through x/y ``points``, refused unless it stays on ``track`` and runs it."""
    from lapsim.track.on_track import check_line
    from lapsim.track.path import Path

    label = f"{line_label} (on {track.name})" if line_label else f"{track.name}: line"
    if len(points) < 4:
        raise TrackError(f"{label}: need at least 4 points to run the course, got {len(points)}")
    path = Path.from_points(points[:, 0], points[:, 1], track.closed, track.step, label=label)
    check_line(track, points, path.points, label=label)  # the points, then the spline between
    return path


def _check_sectors(sectors: Any, n_points: int | None = None) -> int:
    ok = isinstance(sectors, (int, np.integer)) and not isinstance(sectors, bool)
    if not ok or not 1 <= sectors <= MAX_SECTORS:
        raise SimulationError(
            f"sectors must be a whole number from 1 to {MAX_SECTORS}, got {sectors!r}"
        )
    if n_points is not None and sectors > n_points - 1:
        raise SimulationError(
            f"sectors = {sectors} is more than the {n_points - 1} sectors the line's "
            f"{n_points} points allow"
        )
    return int(sectors)


def simulate_lap(
    where: Track | Path,
    vehicle: Vehicle,
    *,
    line: Any = None,
    sectors: int = 3,
    name: str | None = None,
    line_label: str | None = None,
    gears: Any = None,
    driver: DriverLimits | None = None,
) -> LapResult:
    """Fastest speed profile a car can drive along a line, with its powertrain state.

    Parameters
    ----------
    where : Track or Path
        A track (its centerline is driven unless ``line`` is given) or a ready path. Closed
        paths are driven as a flying lap (the speed at the start equals the speed at the end);
        open paths from a standing start.
    vehicle : Vehicle
        A validated vehicle (see :func:`lapsim.load_vehicle`).
    line : array_like, optional
        With a Track: one lambda per gate (0 = left boundary, 1 = right) or an (n, 2) array of
        x/y points of the line to drive. An x/y line must stay within the boundaries (plus
        :data:`lapsim.track.on_track.LINE_TOLERANCE`) and run the whole course once, in the
        driving direction; otherwise a TrackError names the first point off the track.
    sectors : int
        Number of sectors of equal length for :attr:`LapResult.sector_times`: a whole number
        from 1 to :data:`MAX_SECTORS`, and fewer than the points of the line.
    name : str, optional
        Track name for the result (default: the track's name, or empty for a bare path).
    line_label : str, optional
        What to call ``line`` in error messages, e.g. the file it was read from (the command
        line passes ``--line``); default "<track>: line".
    gears : "driver", "optimal" or array of int, optional
        ``"driver"`` (default; also None): the driver model's own choice at each point
        (:func:`lapsim.simulate.driving.choose_gear`). ``"optimal"``: the least-time schedule
        of the exact dynamic programme (:func:`lapsim.simulate.gears.least_time_schedule`,
        with ``driver``'s shift interval and steering rate when given). An array: the gear to
        be in at each point of the line (1 = first): a shift towards it begins where it
        differs from the gear engaged, one gear at a time, and takes the car's shift time
        (:mod:`lapsim.studies.shifts` moves the shift points).
    driver : DriverLimits, optional
        Drive the lap as a human with these limits can (:mod:`lapsim.simulate.driver`: the
        steering rate, pedal rates, pedal change and time between shifts); default: the
        perfect driver, whose pedals and steering follow the car's limits at once.

    Returns
    -------
    LapResult

    Raises
    ------
    TrackError
        With a Track: the car is wider than the track somewhere (the car-fit check the
        optimizers share, :func:`lapsim.track.clearance.lateral_limits`, with no margin), or
        the x/y line leaves the track or does not cover it.
    SimulationError
        Bad ``sectors``, or a car that cannot move.
    """
    from lapsim.track.track import Track

    _check_sectors(sectors)  # the type and the cap, before any work
    if isinstance(where, Track):
        from lapsim.track.clearance import lateral_limits

        lateral_limits(where, vehicle, margin=0.0)  # the car must fit between the boundaries
    path, where_name = _resolve_path(where, line, line_label)
    name = where_name if name is None else name
    if path.x.shape[0] < 3:
        raise SimulationError(f"a path needs at least 3 points, got {path.x.shape[0]}")
    sectors = _check_sectors(sectors, int(path.x.shape[0]))
    from lapsim.simulate import kernel
    from lapsim.simulate.codes import Status

    curvature, seg = kernel_arrays(path)
    if isinstance(gears, str):
        from lapsim.simulate.gears import named_schedule

        gears = named_schedule(gears, path, vehicle, driver)
    schedule = _schedule(gears, vehicle, int(path.x.shape[0]), name)
    if driver is None:
        out = kernel.simulate(packed(vehicle), curvature, seg, bool(path.closed), schedule)
    else:
        from lapsim.simulate import driver as human

        closed = bool(path.closed)
        wheelbase = float(vehicle.chassis.wheelbase)
        cap = human.steering_cap(curvature, seg, wheelbase, driver.steering_rate, closed)
        limits = human.pack_limits(driver)
        out = human.simulate_drivable(
            packed(vehicle), curvature, seg, closed, schedule, limits, cap
        )
    if out.status == Status.STALLED:
        i = int(np.argmax(out.trace["dt"] == 0.0))
        raise SimulationError(
            f"the car cannot move at s = {path.distance[i]:.1f} m of {name or 'the path'}: no "
            "drive force at standstill (check the torque curve, launch speed and first gear)"
        )
    if out.status == Status.NOT_PERIODIC:
        warnings.warn(
            f"flying lap of {name or 'the path'}: the speed at the start still changed after "
            f"{out.passes} laps; the lap time may be off slightly",
            ConvergenceWarning,
            stacklevel=2,
        )
    return _build_result(path, vehicle, name, sectors, out, seg)


def kernel_arrays(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's inputs of a path: curvature per point [1/m] and the length of the segment
    from each point to the next [m] (an open path's last entry 0).

    Copies, so always writable: numba compiles a kernel once per argument type, and a
    read-only array (a Path's own) is another type than the writable ones of every other
    caller (an open path's segments, the gates method's lines)."""
    curvature = np.array(path.curvature, dtype=float)
    seg = np.array(path.segment_length, dtype=float)
    if not path.closed:
        seg = np.append(seg, 0.0)
    return curvature, seg


def _schedule(gears: Any, vehicle: Vehicle, n: int, name: str | None) -> np.ndarray:
    """The kernel's gear schedule (0 = first) from ``gears`` (1 = first, one per point)."""
    from lapsim.simulate import kernel

    if gears is None:
        return kernel.NO_SCHEDULE
    where = name or "the path"
    try:
        arr = np.asarray(gears)
    except (TypeError, ValueError):
        raise SimulationError(f"{where}: gears must be whole numbers, one per point") from None
    n_gears = len(vehicle.transmission.gear_ratios)
    if arr.shape != (n,):
        raise SimulationError(
            f"{where}: gears must have one value per point ({n}), got shape {arr.shape}"
        )
    if arr.dtype.kind not in "iu" and not (
        arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))
    ):
        raise SimulationError(f"{where}: gears must be whole numbers (1 = first gear)")
    arr = arr.astype(np.int64)
    bad = np.flatnonzero((arr < 1) | (arr > n_gears))
    if bad.size:
        raise SimulationError(
            f"{where}: gear {arr[bad[0]]} at point {bad[0]}; the car has gears 1 to {n_gears}"
        )
    return np.ascontiguousarray(arr - 1)


def _build_result(path, vehicle, name, sectors, out, seg) -> LapResult:
    from lapsim.simulate import kernel
    from lapsim.simulate.result import LapResult

    cols = kernel.lap_columns(out.trace, seg, bool(path.closed))
    speed, time = cols.speed, cols.time
    n = speed.shape[0]
    lap_time = float(cols.lap_time)
    length = float(path.length)
    distance = path.distance
    # sector boundaries: time at equal shares of the length (the lap ends at ``length``)
    marks = [0.0] * (sectors + 1)
    marks[-1] = lap_time
    if sectors > 1:
        at = np.linspace(0.0, length, sectors + 1)[1:-1]
        k = np.clip(np.searchsorted(distance, at, side="right") - 1, 0, n - 1)
        nxt_d = np.where(k + 1 < n, distance[np.minimum(k + 1, n - 1)], length)
        nxt_t = np.where(k + 1 < n, time[np.minimum(k + 1, n - 1)], lap_time)
        frac = (at - distance[k]) / np.maximum(nxt_d - distance[k], 1e-12)
        marks[1:-1] = (time[k] + frac * (nxt_t - time[k])).tolist()
    curvature = path.curvature
    travel = None
    if vehicle.suspension is not None:
        from lapsim.vehicle.params import GRAVITY
        from lapsim.vehicle.suspension import lap_travel

        travel = lap_travel(vehicle, speed, cols.accel_long, speed * speed * curvature, GRAVITY)
    return LapResult(
        distance=distance,
        time=time,
        x=path.x,
        y=path.y,
        curvature=curvature,
        speed=speed,
        speed_bound=out.bound,
        accel_long=cols.accel_long,
        gear=cols.gear,
        engine_speed=cols.engine_speed,
        throttle=cols.throttle,
        brake=cols.brake,
        limit=cols.limit,
        shift=cols.shift,
        shift_elapsed=cols.shift_elapsed,
        engine_torque=cols.torque,
        lap_time=lap_time,
        sector_times=tuple(b - a for a, b in pairwise(marks)),
        length=length,
        closed=bool(path.closed),
        wheelbase=float(vehicle.chassis.wheelbase),
        track=name,
        vehicle=vehicle.name,
        passes=int(out.passes),
        suspension=travel,
    )
