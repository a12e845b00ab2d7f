"""The vehicle as one typed, immutable record of SI numbers: what the physics functions read.

:func:`pack_vehicle` copies a validated :class:`~lapsim.vehicle.config.Vehicle` into a
:class:`PackedVehicle`: a :class:`VehicleParams` (NamedTuple of floats and the driven axle as
an int), the argument of every function in :mod:`lapsim.vehicle`, and a
:class:`VehicleTables` (the gear ratios, torque curve and grip factor as arrays). The lap
simulation's compiled kernel takes both. Defaults are resolved by the vehicle config, never
here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lapsim.vehicle.suspension import lateral_transfer_gradients

if TYPE_CHECKING:
    from lapsim.vehicle.config import Vehicle

GRAVITY = 9.80665  # [m s^-2], standard gravity

#: Codes of the driven axle in :attr:`VehicleParams.driven`.
DRIVEN_FRONT = 0
DRIVEN_REAR = 1
DRIVEN_ALL = 2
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


class VehicleTables(NamedTuple):
    """The tables of a car: gears, torque curve, grip factor against speed (all SI)."""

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
    """A car for the lap simulation's kernel: its numbers and its tables.

    They are two records because numba passes a record that holds arrays with reference
    counting at every call: the physics functions, called millions of times a lap, take the
    numbers only, and the few that read a table are given the arrays they read.
    """

    params: VehicleParams
    tables: VehicleTables


def _array(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=float)


def pack_vehicle(vehicle: Vehicle) -> PackedVehicle:
    """The :class:`PackedVehicle` of a validated vehicle (resolved defaults, SI)."""
    ch, aero, tire = vehicle.chassis, vehicle.aero, vehicle.tire
    eng, tr, br = vehicle.engine, vehicle.transmission, vehicle.brakes
    turbo = eng.turbo
    speed_cap = vehicle.top_speed
    transfer_front, transfer_rear = lateral_transfer_gradients(vehicle, GRAVITY)
    grip_speed = np.arange(0.0, speed_cap + 2 * GRIP_SPEED_STEP, GRIP_SPEED_STEP)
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
    )
    tables = VehicleTables(
        ratios=_array(vehicle.overall_ratios),
        curve_speed=_array(eng.torque_curve.speed),
        curve_torque=_array(eng.torque_curve.torque),
        grip_speed=_array(grip_speed),
        grip_value=_array(tire.grip_factor(grip_speed)),
        grip_value_rear=_array(tire.grip_factor(grip_speed, rear=True)),
        slip_angle=_array(_slip_angles(vehicle)),
    )
    return PackedVehicle(params, tables)


def _slip_angles(vehicle: Vehicle) -> np.ndarray:
    mf = vehicle.tire.magic_formula
    if mf is None:
        return np.zeros(SLIP_TABLE_POINTS)
    from lapsim.vehicle.tire import slip_table

    return slip_table(mf.B, mf.C, mf.E, SLIP_TABLE_POINTS)[1]
