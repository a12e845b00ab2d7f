"""The vehicle as one typed, immutable record of SI numbers: what the physics functions read.

:func:`pack_vehicle` copies a validated :class:`~lapsim.vehicle.config.Vehicle` into a
:class:`PackedVehicle`: a :class:`VehicleParams` (NamedTuple of floats, the driven axle as an
int, and the :class:`~lapsim.vehicle.table.TableLayout` of its tables), the argument of every
function in :mod:`lapsim.vehicle`, and its flat table (gear ratios, torque curve, grip factors,
slip angles and the limit envelope of :mod:`lapsim.vehicle.envelope`, in one array: see
:mod:`lapsim.vehicle.table` for why one). The lap simulation's compiled kernel takes both.
Defaults are resolved by the vehicle config, never here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lapsim.vehicle.powertrain import DRIVEN_ALL, DRIVEN_FRONT, DRIVEN_REAR
from lapsim.vehicle.suspension import lateral_transfer_gradients
from lapsim.vehicle.table import TableLayout

if TYPE_CHECKING:
    from lapsim.vehicle.config import Vehicle

GRAVITY = 9.80665  # [m s^-2], standard gravity

_DRIVEN = {"front": DRIVEN_FRONT, "rear": DRIVEN_REAR, "all": DRIVEN_ALL}

#: Speed grid on which the tyre grip response surface is sampled. [m s^-1]
GRIP_SPEED_STEP = 0.5
#: Points of the slip-angle table over the used share of the lateral force (0 to 1). [-]
SLIP_TABLE_POINTS = 257


class VehicleParams(NamedTuple):
    """The numbers of a car for the physics functions, all SI (see :func:`pack_vehicle`)."""

    mass: float  # [kg]
    gravity: float  # [m s^-2]
    wheelbase: float  # [m]
    cg_to_front: float  # distance from the centre of gravity to the front axle [m]
    cg_to_rear: float  # ... to the rear axle [m]
    cg_height: float  # [m]
    weight_front: float  # static share of the weight on the front axle [-]
    track_front: float  # [m]
    track_rear: float  # [m]
    transfer_front: float  # lateral load transfer of the front axle per lateral accel. [kg]
    transfer_rear: float  # ... of the rear axle [kg]
    drag_area: float  # Cd A [m^2]
    lift_area: float  # Cl A, positive = downforce [m^2]
    aero_front: float  # share of the downforce on the front axle [-]
    air_density: float  # [kg m^-3]
    wheel_radius: float  # [m]
    mu_long: float  # longitudinal friction at the reference load [-]
    mu_lat: float  # lateral friction at the reference load [-]
    load_ref: float  # [N]
    load_sens_lat: float  # load sensitivity of the lateral friction [-]
    load_sens_long: float  # load sensitivity of the longitudinal friction [-]
    rolling: float  # rolling-resistance coefficient [-]
    idle: float  # [rad s^-1]
    rev_limit: float  # [rad s^-1]
    launch: float  # clutch-slip engine speed in first gear [rad s^-1]
    throttle_tau: float  # time constant of the torque build-up [s]
    boost_share: float  # share of the full-load torque from boost; 0 without a turbo [-]
    boost_tau: float  # boost build-up time constant at and above the spool speed [s]
    boost_tau_idle: float  # ... at idle [s]
    spool_speed: float  # [rad s^-1]
    efficiency: float  # driveline [-]
    shift_time: float  # [s]
    driven: int  # DRIVEN_FRONT, DRIVEN_REAR or DRIVEN_ALL
    brake_force: float  # largest force of the brake system [N]
    brake_front: float  # front share of the brake force [-]
    speed_cap: float  # top speed: the rev limit in top gear [m s^-1]
    layout: TableLayout  # where each table lies in the car's flat table


class VehicleTables(NamedTuple):
    """The tables of a car as arrays (views into its flat table): gears, torque curve, grip
    factor against speed (all SI). For Python callers (the optimal control, plots); the
    compiled kernel reads the flat table."""

    ratios: np.ndarray  # overall ratio of each gear [-]
    curve_speed: np.ndarray  # full-load torque table: engine speeds [rad s^-1]
    curve_torque: np.ndarray  # ... torques [N m]
    grip_speed: np.ndarray  # uniform speed grid from 0 of the grip factor [m s^-1]
    grip_value: np.ndarray  # grip factor of the front tyres at their pressure [-]
    grip_value_rear: np.ndarray  # ... of the rear tyres (the same table without per-axle
    #                              pressures) [-]
    slip_angle: np.ndarray  # slip angle at shares 0 .. 1 (uniform) of the peak lateral force;
    #                         zeros without a Magic Formula (no slip model, no slip drag) [rad]


class PackedVehicle(NamedTuple):
    """A car for the lap simulation's kernel: its numbers and its flat table
    (:mod:`lapsim.vehicle.table`)."""

    params: VehicleParams
    table: np.ndarray

    @property
    def tables(self) -> VehicleTables:
        """The tables as arrays (views into :attr:`table`)."""
        lay, tab = self.params.layout, self.table
        return VehicleTables(
            ratios=tab[lay.ratios : lay.ratios + lay.n_gears],
            curve_speed=tab[lay.curve_speed : lay.curve_speed + lay.n_curve],
            curve_torque=tab[lay.curve_torque : lay.curve_torque + lay.n_curve],
            grip_speed=lay.grip_step * np.arange(lay.n_grip),
            grip_value=tab[lay.grip_front : lay.grip_front + lay.n_grip],
            grip_value_rear=tab[lay.grip_rear : lay.grip_rear + lay.n_grip],
            slip_angle=tab[lay.slip : lay.slip + lay.n_slip],
        )


def _array(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=float)


def pack_vehicle(vehicle: Vehicle) -> PackedVehicle:
    """The :class:`PackedVehicle` of a validated vehicle (resolved defaults, SI), with its
    limit envelope (:mod:`lapsim.vehicle.envelope`) built."""
    from lapsim.vehicle.envelope import build
    from lapsim.vehicle.shift_speeds import force_crossings
    from lapsim.vehicle.table import curve_index

    ch, aero, tire = vehicle.chassis, vehicle.aero, vehicle.tire
    eng, tr, br = vehicle.engine, vehicle.transmission, vehicle.brakes
    turbo = eng.turbo
    speed_cap = vehicle.top_speed
    transfer_front, transfer_rear = lateral_transfer_gradients(vehicle, GRAVITY)
    grip_speed = np.arange(0.0, speed_cap + 2 * GRIP_SPEED_STEP, GRIP_SPEED_STEP)
    ratios = _array(vehicle.overall_ratios)
    curve_speed = _array(eng.torque_curve.speed)
    curve_torque = _array(eng.torque_curve.torque)
    slip = _array(_slip_angles(vehicle))
    index_step, index = curve_index(curve_speed)
    parts = [
        ratios,
        curve_speed,
        curve_torque,
        _array(tire.grip_factor(grip_speed)),
        _array(tire.grip_factor(grip_speed, rear=True)),
        slip,
        _array(index),
        np.zeros(len(ratios)),  # the gears' force crossings, filled in below
        np.zeros(len(ratios)),
    ]
    starts = np.concatenate([[0], np.cumsum([len(a) for a in parts])]).astype(int).tolist()
    layout = TableLayout(
        n_gears=len(ratios),
        ratios=starts[0],
        n_curve=len(curve_speed),
        curve_speed=starts[1],
        curve_torque=starts[2],
        n_curve_index=len(index),
        curve_index_step=index_step,
        curve_index=starts[6],
        up_from=starts[7],
        down_below=starts[8],
        grip_step=GRIP_SPEED_STEP,
        n_grip=len(grip_speed),
        grip_front=starts[3],
        grip_rear=starts[4],
        n_slip=len(slip),
        slip=starts[5],
        has_slip=bool(slip[-1] > 0.0),
        bound_x0=0.0,
        bound_dx=0.0,
        n_bound=0,
        bound_speed=-1,
        bound_slope=-1,
        bound_kappa_cap=0.0,
        env_step=0.0,
        n_env_speed=0,
        n_env_ellipse=0,
        accel_lat_max=-1,
        brake_front=-1,
        brake_rear=-1,
        drive_front=-1,
        drive_rear=-1,
        resistance=-1,
    )
    params = VehicleParams(
        mass=float(vehicle.mass),
        gravity=GRAVITY,
        wheelbase=float(ch.wheelbase),
        cg_to_front=float(ch.cg_to_front),
        cg_to_rear=float(ch.cg_to_rear),
        cg_height=float(ch.cg_height),
        weight_front=float(ch.weight_dist_front),
        track_front=float(ch.track_front),
        track_rear=float(ch.track_rear),
        transfer_front=float(transfer_front),
        transfer_rear=float(transfer_rear),
        drag_area=float(aero.drag_area),
        lift_area=float(aero.lift_area),
        aero_front=float(aero.balance_front),
        air_density=float(aero.air_density),
        wheel_radius=float(tire.radius),
        mu_long=float(tire.mu_long),
        mu_lat=float(tire.mu_lat),
        load_ref=float(tire.load_ref),
        load_sens_lat=float(tire.load_sensitivity),
        load_sens_long=float(tire.load_sensitivity_longitudinal),
        rolling=float(tire.rolling_resistance),
        idle=float(eng.idle_speed),
        rev_limit=float(eng.rev_limit),
        launch=float(vehicle.launch_speed),
        throttle_tau=float(eng.throttle_time_constant),
        boost_share=float(turbo.boost_share) if turbo else 0.0,
        boost_tau=float(turbo.time_constant) if turbo else 0.0,
        boost_tau_idle=float(turbo.time_constant_idle) if turbo else 0.0,
        spool_speed=float(turbo.spool_speed) if turbo else 0.0,
        efficiency=float(tr.efficiency),
        shift_time=float(tr.shift_time),
        driven=_DRIVEN[tr.driven_axle],
        brake_force=float(vehicle.brake_force_max),
        brake_front=float(br.bias_front),
        speed_cap=float(speed_cap),
        layout=layout,
    )
    table = np.concatenate(parts)
    up, down = force_crossings(params, table)
    table[layout.up_from : layout.up_from + len(ratios)] = up
    table[layout.down_below : layout.down_below + len(ratios)] = down
    fields, envelope = build(params, table)
    params = params._replace(layout=layout._replace(**fields))
    return PackedVehicle(params, np.ascontiguousarray(np.concatenate([table, envelope])))


def _slip_angles(vehicle: Vehicle) -> np.ndarray:
    mf = vehicle.tire.magic_formula
    if mf is None:
        return np.zeros(SLIP_TABLE_POINTS)
    from lapsim.vehicle.tire import slip_table

    return slip_table(mf.B, mf.C, mf.E, SLIP_TABLE_POINTS)[1]
