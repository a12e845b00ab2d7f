"""The gearbox of the minimum-time optimal control: the gears, shifts and torque lag the lap
simulation drives, as constraints at the stations of the grid.

The lap simulation (:mod:`lapsim.simulate.driving`) drives a gear at every point, cuts the
drive torque for the shift time where the gear changes, caps the speed at the rev limit of the
gear engaged, and builds the delivered engine torque up with the throttle and turbo lags of
:func:`lapsim.vehicle.response.torque_build_up`. The optimal control cannot choose a gear (an
integer), so it is given a schedule: :class:`GridSchedule`, the gear at each station and the
share of each station's cell (half a step each side) that a shift in progress coasts, taken
from a lap simulation (:func:`schedule_on_grid`); :mod:`lapsim.optimize.mintime` repeats
optimal control, lap simulation of its line, schedule until the schedule stops changing.

At station ``k`` with the overall ratio ``i`` of its gear, coast share ``c``, engine speed
``w = v i / r`` (at least the launch speed in first gear: the clutch slips,
:func:`~lapsim.vehicle.powertrain.clutch_slip_smooth`) and full-load torque ``T_f(w)``, for
the longitudinal tyre force ``F_x`` (drive if positive):

* ``F_x <= (1 - c) F(T_f)``, ``F(T) = T i eta / r``
  (:func:`~lapsim.vehicle.powertrain.wheel_force`): no drive over the distance a shift
  takes; ``v <= w_max r / i``, the rev limit of the gear
  (:func:`~lapsim.vehicle.powertrain.rev_limit_speed`).
* With a lag (:func:`~lapsim.vehicle.response.lags`), the torque ``T_k`` left by the station
  before is a variable: ``F_x <= (1 - c) F(A_k)`` with the torque available
  ``A_k = D + (T_f - D) b_k``, ``D = max(T_k, 0)`` the torque delivered
  (:meth:`Gearbox.delivered`) and ``b_k`` the share of the gap that
  :func:`~lapsim.vehicle.response.torque_build_up` closes over the time the schedule's lap
  drove the cell in gear, at its engine speed there (a number per station, so the constraint
  is linear in ``T_k``; when the rounds end that lap is the optimal control's own to within
  their agreement). The next station's ``T_{k+1} = c T_k + F_x / F(1)``: over the shift the
  torque before it is kept, over the rest the torque the longitudinal force asks is left,
  negative when it brakes (so that ``max(T, 0)`` delivers none: a brake or a lift cuts the
  torque, as in the kernel); the torque available instead where the lap simulation was on the
  limiter (the limiter cuts what the engine gives, not the boost behind it).

The torque curve is a cubic B-spline through :func:`~lapsim.vehicle.powertrain.limiter_torque`
sampled every :data:`TORQUE_STEP`, held at its first value below the table (the schedule never
asks for a gear below idle: the driver shifts down there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import casadi as ca
import numpy as np

from lapsim.vehicle.powertrain import (
    clutch_slip_smooth,
    engine_speed_from_road_speed,
    engine_speed_in_gear,
    limiter_torque,
    rev_limit_speed,
    wheel_force,
)
from lapsim.vehicle.response import lags, torque_build_up
from lapsim.vehicle.smooth import smooth_max

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult
    from lapsim.vehicle.params import PackedVehicle, VehicleParams

#: Engine-speed spacing of the samples of the torque curve the spline goes through. [rad s^-1]
TORQUE_STEP = 2.0
#: Two schedules with the same shifts, each moved by at most this many stations, count as
#: the same (:meth:`GridSchedule.matches`): a shift point is resolved to a station's cell,
#: and the rounds move the cells of some shifts back and forth by one or two. [-]
SHIFT_MOVE = 2
#: A cell whose share in gear (1 - coast) is below this takes the torque the longitudinal
#: force asks in proportion (all of it from this share on): a cell all shift keeps the torque
#: before the shift whatever the brakes do, as the lap simulation does, and the weight goes
#: to 0 continuously with the share in gear. [-]
SHIFT_END = 0.05
#: Width, as a share of the largest torque, over which the delivered torque ``max(T, 0)`` is
#: rounded (:func:`~lapsim.vehicle.smooth.smooth_max`). [-]
TORQUE_SMOOTHING = 0.01


def _near(a: np.ndarray, b: np.ndarray, stations: int, closed: bool) -> bool:
    """Whether each ``a[i]`` is among ``b[i - stations : i + stations + 1]``."""
    found = a == b
    for k in range(1, stations + 1):
        for shift in (k, -k):
            if closed:
                moved = np.roll(b, shift)
            else:
                moved = (
                    np.concatenate([np.full(k, b[0]), b[:-k]])
                    if shift > 0
                    else (np.concatenate([b[k:], np.full(k, b[-1])]))
                )
            found |= a == moved
    return bool(found.all())


@dataclass(frozen=True, slots=True, eq=False)
class GridSchedule:
    """A gear schedule on the stations of the optimization grid.

    Attributes
    ----------
    gear : ndarray of int
        Gear at each station, 0 = first. [-]
    coast : ndarray
        Share of each station's cell (half a step each side) without drive torque: a shift in
        progress. [-]
    limiter : ndarray of bool
        Whether the lap simulation was on the rev limiter abreast of the station.
    speed : ndarray
        The lap simulation's speed abreast of the station. [m s^-1]
    cell_time : ndarray
        The time it took to drive the station's cell. [s]
    closed : bool
        Whether the grid is a closed lap (its last station is followed by its first).
    """

    gear: np.ndarray
    coast: np.ndarray
    limiter: np.ndarray
    speed: np.ndarray
    cell_time: np.ndarray
    closed: bool = True

    @property
    def shifts(self) -> int:
        """How many times the gear changes along the grid (a closed lap's wrap included)."""
        wrap = int(self.closed and self.gear[0] != self.gear[-1])
        return int(np.count_nonzero(np.diff(self.gear))) + wrap

    def matches(self, other: GridSchedule, stations: int = SHIFT_MOVE) -> bool:
        """Whether ``other`` shifts as often, between the same gears, each shift at most
        ``stations`` stations from this schedule's (every station's gear is one the other
        asks within that many stations, and the other way round). With ``stations = 0``, the
        same gear at every station.
        """
        a, b = np.asarray(self.gear), np.asarray(other.gear)
        if a.shape != b.shape or self.shifts != other.shifts:
            return False
        return _near(a, b, stations, self.closed) and _near(b, a, stations, self.closed)

    @classmethod
    def constant(
        cls, speed: np.ndarray, step: float, gear: int = 0, closed: bool = True
    ) -> GridSchedule:
        """One gear everywhere at the speeds ``speed`` on a grid of spacing ``step`` [m],
        no shift."""
        count = len(speed)
        return cls(
            np.full(count, gear, dtype=np.int64),
            np.zeros(count),
            np.zeros(count, dtype=bool),
            np.asarray(speed, dtype=float),
            step / np.asarray(speed, dtype=float),
            closed,
        )


def schedule_on_grid(
    lap: LapResult,
    along: np.ndarray,
    grid_distance: np.ndarray,
    grid_length: float,
    shift_time: float,
) -> GridSchedule:
    """The schedule of a simulated lap on the grid's stations.

    Parameters
    ----------
    lap : LapResult
        The lap simulation of a line (its gear, shifts and limits per point).
    along : ndarray
        Distance along ``lap``'s path of each station of the grid, increasing from 0. [m]
    grid_distance : ndarray
        Distance of each station along the grid, increasing from 0. [m]
    grid_length : float
        The grid's length (a closed one's to its first station again). [m]
    shift_time : float
        The car's shift time. [s]

    Returns
    -------
    GridSchedule
        The gear of the point at or before each station; each shift's coasting, the share of
        every segment the lap simulation drove without torque (the shift time left over the
        segment's time), moved onto the grid and shared among the stations' cells; the speed
        abreast of each station and the time from the middle of the cell before to that of
        the cell after.
    """
    from lapsim.simulate.codes import Limit

    d, closed = np.asarray(lap.distance, dtype=float), bool(lap.closed)
    n, count = d.size, grid_distance.size
    at = np.clip(np.searchsorted(d, along, side="right") - 1, 0, n - 1)
    gear = np.asarray(lap.gear, dtype=np.int64)[at] - 1
    limiter = np.asarray(lap.limit)[at] == Limit.REV
    period = lap.length if closed else None
    speed = np.interp(along, d, lap.speed, period=period)
    # the time at each station (a closed lap's last stretch runs on to the lap time)
    if closed:
        time = np.interp(along, np.append(d, lap.length), np.append(lap.time, lap.lap_time))
        ahead = np.append(time[1:], time[0] + lap.lap_time)
        behind = np.insert(time[:-1], 0, time[-1] - lap.lap_time)
    else:
        time = np.interp(along, d, lap.time)
        ahead = np.append(time[1:], 2.0 * time[-1] - time[-2])
        behind = np.insert(time[:-1], 0, 2.0 * time[0] - time[1])
    cell_time = 0.5 * (ahead - behind)
    coast = np.zeros(count)
    shifting = np.flatnonzero(np.asarray(lap.shift) != 0)
    if shift_time > 0.0 and shifting.size:
        end_time = lap.lap_time if closed else lap.time[-1]
        dt = np.diff(np.append(lap.time, end_time))
        seg = np.diff(np.append(d, lap.length if closed else d[-1]))
        left = np.maximum(shift_time - np.asarray(lap.shift_elapsed)[shifting], 0.0)
        step_time = dt[shifting]
        share = np.where(step_time > 0.0, np.minimum(left / np.maximum(step_time, 1e-300), 1.0), 0)
        # the coasting stretches on the path, then on the grid (``along`` maps the one onto
        # the other; a closed lap's path ends where the grid ends)
        grid_end = grid_length if closed else grid_distance[-1]
        path_end = lap.length if closed else d[-1]
        knots_path = np.append(along, path_end) if closed else along
        knots_grid = np.append(grid_distance, grid_end) if closed else grid_distance
        start = np.interp(d[shifting], knots_path, knots_grid)
        end = np.interp(d[shifting] + share * seg[shifting], knots_path, knots_grid)
        # each station's cell, from half way to the station before to half way to the next,
        # takes the part of the stretches inside it (a closed lap's stretches are repeated one
        # lap either side so that the wrap is counted; an open one's end cells are halves)
        middle = 0.5 * (grid_distance[1:] + grid_distance[:-1])
        if closed:
            first = 0.5 * (grid_distance[-1] - grid_length + grid_distance[0])
            edges = np.concatenate([[first], middle, [first + grid_length]])
            start = np.concatenate([start - grid_length, start, start + grid_length])
            end = np.concatenate([end - grid_length, end, end + grid_length])
        else:
            edges = np.concatenate([grid_distance[:1], middle, grid_distance[-1:]])
        covered = np.clip(edges[:, None] - start[None, :], 0.0, (end - start)[None, :]).sum(axis=1)
        coast = np.clip(np.diff(covered) / np.diff(edges), 0.0, 1.0)
    return GridSchedule(gear, coast, limiter, speed, cell_time, closed)


@dataclass(frozen=True, slots=True)
class Gearbox:
    """The powertrain of the lap simulation as the optimal control's constraints (see the
    module text). Build with :meth:`from_packed`.

    Attributes
    ----------
    params : VehicleParams
    table : ndarray
        The car's flat table (:mod:`lapsim.vehicle.table`).
    ratios : ndarray
        Overall ratio of each gear. [-]
    torque_speed, torque_value : ndarray
        The samples of the full-load torque curve the spline goes through. [rad s^-1], [N m]
    """

    params: VehicleParams
    table: np.ndarray
    ratios: np.ndarray
    torque_speed: np.ndarray
    torque_value: np.ndarray

    #: The station data each model's equations read, beyond the curvature.
    data_names: ClassVar[tuple[str, ...]] = (
        "ratio",
        "first",
        "coast",
        "driven",
        "limiter",
        "build_up",
    )

    @classmethod
    def from_packed(cls, packed: PackedVehicle) -> Gearbox:
        """The gearbox of a packed car (:func:`lapsim.vehicle.params.pack_vehicle`)."""
        p, tab = packed.params, packed.table
        top = 1.05 * p.rev_limit
        w = np.linspace(0.0, top, max(int(np.ceil(top / TORQUE_STEP)), 16) + 1)
        first = float(packed.tables.curve_speed[0])
        torque = np.array([limiter_torque(p, tab, max(x, first)) for x in w])
        return cls(p, tab, np.array(packed.tables.ratios, dtype=float), w, torque)

    # --- what the models add --------------------------------------------------------------
    @property
    def lags(self) -> bool:
        """Whether the delivered torque lags (then the delivered torque is a variable)."""
        return bool(lags(self.params))

    @property
    def variables(self) -> tuple[str, ...]:
        """The variables the gearbox adds: the delivered torque at the station and the one
        it leaves for the next (linked: ``tq`` at k + 1 equals ``tq_next`` at k)."""
        return ("tq", "tq_next") if self.lags else ()

    @property
    def links(self) -> tuple[tuple[str, str], ...]:
        """``(state, source)``: the state at the next station equals the source here."""
        return (("tq", "tq_next"),) if self.lags else ()

    @property
    def torque_max(self) -> float:
        """The largest full-load torque. [N m]"""
        return float(np.max(self.torque_value))

    def scales(self) -> dict[str, float]:
        return {name: self.torque_max for name in self.variables}

    @property
    def torque_min(self) -> float:
        """The lowest torque the longitudinal force can ask: the brakes' largest force in
        top gear, as a torque (negative). [N m]"""
        p = self.params
        return (
            -1.01
            * p.brake_force
            / float(wheel_force(1.0, self.ratios.min(), p.efficiency, p.wheel_radius))
        )

    def bounds(self) -> dict[str, tuple[float, float]]:
        return {name: (self.torque_min, self.torque_max) for name in self.variables}

    def data(self, schedule: GridSchedule) -> dict[str, np.ndarray]:
        """The station data of a schedule, and ``speed_cap``, the rev limit's road speed in
        the station's gear (the speed bound). [m s^-1]

        ``build_up`` is the share of the gap to the full-load torque that the engine closes
        while the schedule's lap drives the cell in gear
        (:func:`~lapsim.vehicle.response.torque_build_up` at its engine speed there);
        ``driven`` the weight of the torque the longitudinal force asks in the torque left to
        the next station, 1 but for the last :data:`SHIFT_END` of a cell in gear. [-]
        """
        p, tab = self.params, self.table
        gear = np.asarray(schedule.gear, dtype=np.int64)
        ratio = self.ratios[gear]
        coast = np.asarray(schedule.coast, dtype=float)
        v_rev = np.array([rev_limit_speed(p, tab, int(g)) for g in gear])
        in_gear = np.asarray(schedule.cell_time, dtype=float) * (1.0 - coast)
        build_up = np.array(
            [
                torque_build_up(p, dt, engine_speed_in_gear(p, tab, float(v), int(g)))
                for dt, v, g in zip(in_gear, schedule.speed, gear, strict=True)
            ]
        )
        return {
            "ratio": ratio,
            "first": (gear == 0).astype(float),
            "coast": coast,
            "driven": np.minimum((1.0 - coast) / SHIFT_END, 1.0),
            "limiter": np.asarray(schedule.limiter, dtype=float),
            "build_up": build_up,
            "speed_cap": v_rev,
        }

    # --- the physics ----------------------------------------------------------------------
    def engine_speed(self, v, data, ops=ca):
        """Engine speed at road speed ``v`` in the station's gear, with the clutch slipping
        below the launch speed in first gear; ``ops`` as in
        :func:`~lapsim.vehicle.powertrain.clutch_slip_smooth`. [rad s^-1]"""
        p, ratio = self.params, data["ratio"]
        w = engine_speed_from_road_speed(v, ratio, p.wheel_radius)
        return w + data["first"] * (clutch_slip_smooth(p, w, ops) - w)

    def full_torque(self, w):
        """Full-load engine torque at engine speed ``w``, the spline of the torque curve. [N m]"""
        spline = ca.interpolant("torque", "bspline", [self.torque_speed], self.torque_value)
        return spline(w)

    def force(self, torque, data):
        """The drive force of an engine torque in the station's gear. [N]"""
        p = self.params
        return wheel_force(torque, data["ratio"], p.efficiency, p.wheel_radius)

    def delivered(self, torque, ops=ca):
        """The torque the engine delivers from the torque the step before left: ``max(T,
        0)`` (a brake or a lift, a negative torque asked, cuts it), the corner rounded over
        :data:`TORQUE_SMOOTHING` of the largest torque. [N m]"""
        return smooth_max(torque, 0.0, TORQUE_SMOOTHING * self.torque_max, ops)

    def constraints(self, v, fx, z: dict, data: dict, weight: float) -> list:
        """The gearbox's constraints at one station, ``(expression, lower, upper)``: forces
        over ``weight`` [N], torques over the largest torque. ``v`` is the speed [m s^-1],
        ``fx`` the longitudinal tyre force [N] (where a shift takes the whole cell, the
        limits leave ``fx <= 0``: a coast or the brakes), ``z`` the variables (``tq``,
        ``tq_next`` with a lag).

        ``tq_next`` is the torque left to the next station (an equality: more torque there
        never hurts, so an upper bound would leave it to the barrier): the torque ``fx`` asks
        of the engine, negative when braking, and the torque delivered there is
        ``max(tq, 0)``, so a brake or a lift cuts it. (Bounding it by the smooth drive part of
        ``fx`` from above and by 0 from below instead leaves a sliver between the two where
        the car brakes, which the interior-point solver keeps open only by braking less; an
        upper bound alone lets the barrier park it half way down, where ``max(tq, 0)`` has
        no slope: a stationary point slower than the lap simulation.)
        """
        drive = 1.0 - data["coast"]
        w = self.engine_speed(v, data)
        full = self.full_torque(w)
        out = [((fx - drive * self.force(full, data)) / weight, -np.inf, 0.0)]
        if not self.lags:
            return out
        tq, tq_next = z["tq"], z["tq_next"]
        delivered = self.delivered(tq)
        available = delivered + (full - delivered) * data["build_up"]
        out.append(((fx - drive * self.force(available, data)) / weight, -np.inf, 0.0))
        asked = fx / self.force(1.0, data)
        limiter = data["limiter"]
        # what the engine delivers at the next station: over the share of the cell that a
        # shift takes, the torque before it; over the rest, the torque used (or, on the
        # limiter, the torque available). A cell all shift keeps the torque whatever the
        # brakes do ("driven" takes the torque asked away there, see ``data``)
        kept = (
            data["coast"] * tq
            + data["driven"] * (1.0 - limiter) * asked
            + drive * limiter * available
        )
        out.append(((tq_next - kept) / self.torque_max, 0.0, 0.0))
        return out

    # --- numbers for the start ------------------------------------------------------------
    def full_force_values(self, v, data) -> np.ndarray:
        """The full-load drive force at speeds ``v`` (one per station), less the shifts. [N]"""
        w = self.engine_speed(np.asarray(v, dtype=float), data, np)
        torque = np.interp(w, self.torque_speed, self.torque_value)
        return (1.0 - data["coast"]) * self.force(torque, data)

    def initial(self, v, fx, data) -> dict[str, np.ndarray]:
        """Starting values of the gearbox's variables from a speed and longitudinal force
        profile: the torque used at each station, delivered at the next."""
        if not self.lags:
            return {}
        asked = np.asarray(fx) / self.force(1.0, data)
        tq_next = np.clip(asked, self.torque_min, self.torque_max)
        return {"tq": np.roll(tq_next, 1), "tq_next": tq_next}
