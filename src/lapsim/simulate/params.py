"""Pack a :class:`~lapsim.vehicle.config.Vehicle` into the arrays the compiled kernel reads."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lapsim.simulate import kernel as k

GRAVITY = 9.80665  # [m s^-2], standard gravity

#: Shortest time between two shifts in opposite directions (stops gear hunting). [s]
GEAR_HOLD_TIME = 1.0
#: A non-forced shift needs this much more drive force in the new gear. [-]
GEAR_HYSTERESIS = 0.02
#: Speed grid on which the tire grip response surface is sampled for the kernel. [m s^-1]
_GRIP_SPEED_STEP = 0.5

_DRIVEN = {"front": k.DRIVEN_FRONT, "rear": k.DRIVEN_REAR, "all": k.DRIVEN_ALL}


@dataclass(frozen=True, slots=True)
class PackedVehicle:
    """A vehicle as flat arrays for the kernel (all SI)."""

    params: np.ndarray  # (N_PARAMS,)
    ratios: np.ndarray  # overall ratio per gear [-]
    curve_speed: np.ndarray  # [rad s^-1]
    curve_torque: np.ndarray  # [N m]
    grip_speed: np.ndarray  # [m s^-1]
    grip_value: np.ndarray  # [-]


def pack_vehicle(vehicle) -> PackedVehicle:
    """Flatten a validated vehicle into a :class:`PackedVehicle`."""
    ch, aero, tire = vehicle.chassis, vehicle.aero, vehicle.tire
    eng, tr, br = vehicle.engine, vehicle.transmission, vehicle.brakes
    p = np.zeros(k.N_PARAMS)
    p[k.P_MASS] = vehicle.mass
    p[k.P_GRAVITY] = GRAVITY
    p[k.P_WHEELBASE] = ch.wheelbase
    p[k.P_CG_HEIGHT] = ch.cg_height
    p[k.P_WEIGHT_FRONT] = ch.weight_dist_front
    p[k.P_TRACK_FRONT] = ch.track_front
    p[k.P_TRACK_REAR] = ch.track_rear
    roll_front = ch.roll_stiffness_front
    p[k.P_ROLL_FRONT] = ch.weight_dist_front if roll_front is None else roll_front
    p[k.P_DRAG_AREA] = aero.drag_area
    p[k.P_LIFT_AREA] = aero.lift_area
    p[k.P_AERO_FRONT] = aero.balance_front
    p[k.P_AIR_DENSITY] = aero.air_density
    p[k.P_WHEEL_RADIUS] = tire.radius
    p[k.P_MU_LONG] = tire.mu_long
    p[k.P_MU_LAT] = tire.mu_lat
    p[k.P_LOAD_REF] = tire.load_ref
    p[k.P_LOAD_SENS] = tire.load_sensitivity
    p[k.P_LOAD_SENS_LONG] = tire.load_sensitivity_longitudinal
    p[k.P_ROLLING] = tire.rolling_resistance
    p[k.P_IDLE] = eng.idle_speed
    p[k.P_REV_LIMIT] = eng.rev_limit
    p[k.P_THROTTLE_TAU] = eng.throttle_time_constant
    launch = tr.launch_speed
    p[k.P_LAUNCH] = 1.5 * eng.idle_speed if launch is None else launch
    p[k.P_EFFICIENCY] = tr.efficiency
    p[k.P_SHIFT_TIME] = tr.shift_time
    p[k.P_DRIVEN] = _DRIVEN[tr.driven_axle]
    p[k.P_BRAKE_FORCE] = br.max_force if br.max_force is not None else vehicle.mass * br.max_decel
    p[k.P_BRAKE_FRONT] = br.bias_front
    p[k.P_GEAR_HOLD] = GEAR_HOLD_TIME
    p[k.P_GEAR_HYSTERESIS] = GEAR_HYSTERESIS
    p[k.P_INV_LOAD_REF] = 1.0 / tire.load_ref
    p[k.P_H_OVER_L] = ch.cg_height / ch.wheelbase
    p[k.P_ROLL_ARM_FRONT] = ch.cg_height * p[k.P_ROLL_FRONT] / ch.track_front
    p[k.P_ROLL_ARM_REAR] = ch.cg_height * (1.0 - p[k.P_ROLL_FRONT]) / ch.track_rear
    ratios = np.asarray(tr.gear_ratios, dtype=float) * tr.primary_ratio * tr.final_drive
    p[k.P_SPEED_CAP] = eng.rev_limit * tire.radius / ratios[-1]
    curve_speed = np.ascontiguousarray(eng.torque_curve.speed, dtype=float)
    curve_torque = np.ascontiguousarray(eng.torque_curve.torque, dtype=float)
    grip_speed = np.arange(0.0, p[k.P_SPEED_CAP] + 2 * _GRIP_SPEED_STEP, _GRIP_SPEED_STEP)
    grip_value = np.ascontiguousarray(tire.grip_factor(grip_speed), dtype=float)
    return PackedVehicle(p, ratios, curve_speed, curve_torque, grip_speed, grip_value)
