"""Engine and driveline: engine speed, torque at the wheels, the drive force of a gear, and how
the drive force is shared by the wheels.

All engine speeds are in rad/s (the command line and the files show rpm). The drive force of
the driven axle is split equally between its two wheels (an open differential); with all
wheels driven, the front axle takes the static front weight share (a fixed centre split).

References
----------
T. D. Gillespie, *Fundamentals of Vehicle Dynamics*, SAE, 1992, ch. 2 (tractive effort from the
torque curve, gearing and driveline efficiency).
"""

from __future__ import annotations

import math

import numpy as np

from lapsim._jit import register_jitable
from lapsim.vehicle.params import DRIVEN_FRONT, DRIVEN_REAR
from lapsim.vehicle.smooth import smooth_max

#: An engine speed this close below the rev limit counts as at it. [-]
REV_LIMIT_TOL = 1e-9
#: Width over which :func:`engine_speed_slipping_smooth` rounds the corner at the launch
#: speed. [rad s^-1]
LAUNCH_SMOOTHING = 10.0


@register_jitable
def engine_speed_from_road_speed(speed, overall_ratio, wheel_radius):
    """Engine speed with the clutch closed, ``v / r * i``.

    Parameters
    ----------
    speed : float
        Road speed. [m s^-1]
    overall_ratio : float
        Gear ratio times primary and final drive. [-]
    wheel_radius : float
        Loaded rolling radius. [m]

    Returns
    -------
    float
        Engine speed. [rad s^-1]

    >>> round(engine_speed_from_road_speed(30.0, 10.0, 0.3), 6)
    1000.0
    """
    return speed / wheel_radius * overall_ratio


def engine_speed_slipping_smooth(speed, overall_ratio, wheel_radius, launch, ops=math):
    """Engine speed in first gear with the clutch slipping below the launch speed,
    ``max(v / r * i, launch)`` as :func:`gear_force` and the lap simulation hold it, with the
    corner rounded over :data:`LAUNCH_SMOOTHING` (:func:`~lapsim.vehicle.smooth.smooth_max`):
    the optimal control's variant, plain arithmetic through ``ops`` (``math`` or ``casadi``).
    [rad s^-1]

    >>> round(engine_speed_slipping_smooth(30.0, 10.0, 0.3, 400.0), 3)  # well above launch
    1000.042
    """
    w = engine_speed_from_road_speed(speed, overall_ratio, wheel_radius)
    return smooth_max(w, launch, LAUNCH_SMOOTHING, ops)


@register_jitable
def engine_torque(engine_speed, curve_speed, curve_torque):
    """Full-load engine torque, linearly interpolated in the torque table (0 outside it).

    Parameters
    ----------
    engine_speed : float
        Engine speed. [rad s^-1]
    curve_speed : ndarray
        Increasing table speeds. [rad s^-1]
    curve_torque : ndarray
        Full-load torque at those speeds. [N m]

    Returns
    -------
    float
        Torque. [N m]
    """
    n = curve_speed.shape[0]
    if engine_speed < curve_speed[0] or engine_speed > curve_speed[n - 1]:
        return 0.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if curve_speed[mid] <= engine_speed:
            lo = mid
        else:
            hi = mid
    span = curve_speed[hi] - curve_speed[lo]
    if span <= 0.0:
        return curve_torque[lo]
    frac = (engine_speed - curve_speed[lo]) / span
    return curve_torque[lo] + frac * (curve_torque[hi] - curve_torque[lo])


@register_jitable
def wheel_force(engine_torque_value, overall_ratio, efficiency, wheel_radius):
    """Drive force at the contact patches from an engine torque.

    Parameters
    ----------
    engine_torque_value : float
        Engine torque. [N m]
    overall_ratio : float
        Gear ratio times primary and final drive. [-]
    efficiency : float
        Driveline efficiency. [-]
    wheel_radius : float
        Loaded rolling radius. [m]

    Returns
    -------
    float
        Drive force. [N]

    >>> round(wheel_force(100.0, 10.0, 0.9, 0.3), 6)
    3000.0
    """
    return engine_torque_value * overall_ratio * efficiency / wheel_radius


@register_jitable
def gear_force(p, t, speed, gear):
    """Full-load drive force in ``gear`` (0 = first) at a road speed. [N]

    The engine turns at the road speed through the gear, held at the launch speed in first
    gear (clutch slip); no force at or above the rev limit, or below idle in the other gears.
    ``p`` and ``t`` are the car's :class:`~lapsim.vehicle.params.VehicleParams` and
    :class:`~lapsim.vehicle.params.VehicleTables`.
    """
    ratio = t.ratios[gear]
    w = engine_speed_from_road_speed(speed, ratio, p.wheel_radius)
    if w >= p.rev_limit * (1.0 - REV_LIMIT_TOL):
        return 0.0
    if gear == 0:
        w = max(w, p.launch)
    elif w < p.idle:
        return 0.0
    torque = engine_torque(w, t.curve_speed, t.curve_torque)
    return wheel_force(torque, ratio, p.efficiency, p.wheel_radius)


@register_jitable
def drive_wheel_shares(p):
    """Share of the drive force on each front wheel and on each rear wheel. [-]

    >>> from types import SimpleNamespace
    >>> drive_wheel_shares(SimpleNamespace(driven=1, weight_front=0.45))
    (0.0, 0.5)
    """
    if p.driven == DRIVEN_FRONT:
        return 0.5, 0.0
    if p.driven == DRIVEN_REAR:
        return 0.0, 0.5
    return 0.5 * p.weight_front, 0.5 * (1.0 - p.weight_front)


def drive_force_envelope(p, t, step: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Full-load drive force in the best gear against road speed, 0 to the top speed.

    In each gear the force of :func:`gear_force`, with the engine held at the rev limit once it
    reaches it (as the lap simulation drives there); the upper envelope over the gears, the
    force of a powertrain that shifts without losing time.

    Parameters
    ----------
    p, t : VehicleParams, VehicleTables
    step : float
        Sampling step. [m s^-1]

    Returns
    -------
    speed, force : ndarray
        [m s^-1], [N]
    """
    cap = float(p.speed_cap)
    speed = np.linspace(0.0, cap, max(int(np.ceil(cap / step)), 8) + 1)
    force = np.zeros_like(speed)
    for i, v in enumerate(speed):
        best = 0.0
        for g, ratio in enumerate(t.ratios):
            w = engine_speed_from_road_speed(v, ratio, p.wheel_radius)
            if w > p.rev_limit * (1.0 + REV_LIMIT_TOL) or (g > 0 and w < p.idle):
                continue
            if g == 0:
                w = max(w, p.launch)
            torque = engine_torque(min(w, p.rev_limit), t.curve_speed, t.curve_torque)
            best = max(best, wheel_force(torque, ratio, p.efficiency, p.wheel_radius))
        force[i] = best
    return speed, force
