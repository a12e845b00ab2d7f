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
from lapsim.vehicle.smooth import smooth_max
from lapsim.vehicle.table import full_load_torque, gear_ratio, sorted_at

#: Codes of the driven axle in :attr:`lapsim.vehicle.params.VehicleParams.driven`.
DRIVEN_FRONT = 0
DRIVEN_REAR = 1
DRIVEN_ALL = 2

#: An engine speed this close below the rev limit counts as at it. [-]
REV_LIMIT_TOL = 1e-9
#: Width over which :func:`clutch_slip_smooth` rounds the corner at the launch speed.
#: [rad s^-1]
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


@register_jitable
def road_speed_from_engine_speed(engine_speed, overall_ratio, wheel_radius):
    """Road speed with the clutch closed at an engine speed, ``w r / i``. [m s^-1]

    >>> round(road_speed_from_engine_speed(1000.0, 10.0, 0.3), 6)
    30.0
    """
    return engine_speed * wheel_radius / overall_ratio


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

    The compiled kernel reads the same table from the car's flat table
    (:func:`lapsim.vehicle.table.full_load_torque`), by the same interpolation.

    >>> import numpy as np
    >>> float(engine_torque(150.0, np.array([100.0, 200.0]), np.array([10.0, 20.0])))
    15.0
    """
    n = curve_speed.shape[0]
    return sorted_at(np.concatenate((curve_speed, curve_torque)), 0, n, n, engine_speed, 0.0)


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
def clutch_slip(p, engine_speed, gear):
    """The engine speed with the clutch slipping in first gear (``gear`` 0): at least the
    launch speed there; the clutch-closed ``engine_speed`` in every other gear. [rad s^-1]"""
    if gear == 0 and engine_speed < p.launch:
        return p.launch
    return engine_speed


def clutch_slip_smooth(p, engine_speed, ops=math):
    """:func:`clutch_slip` in first gear, ``max(w, launch)``, with the corner rounded over
    :data:`LAUNCH_SMOOTHING` (:func:`~lapsim.vehicle.smooth.smooth_max`): the optimal
    control's variant, plain arithmetic through ``ops`` (``math``, ``numpy`` or ``casadi``).
    [rad s^-1]

    >>> from types import SimpleNamespace
    >>> round(clutch_slip_smooth(SimpleNamespace(launch=400.0), 1000.0), 3)  # well above
    1000.042
    """
    return smooth_max(engine_speed, p.launch, LAUNCH_SMOOTHING, ops)


@register_jitable
def engine_speed_in_gear(p, tab, speed, gear):
    """Engine speed at a road speed in ``gear`` (0 = first), with :func:`clutch_slip`.
    [rad s^-1]

    ``p`` and ``tab`` are the car's :class:`~lapsim.vehicle.params.VehicleParams` and flat
    table (:mod:`lapsim.vehicle.table`).
    """
    w = engine_speed_from_road_speed(speed, gear_ratio(p, tab, gear), p.wheel_radius)
    return clutch_slip(p, w, gear)


@register_jitable
def rev_limit_speed(p, tab, gear):
    """Road speed at the rev limit in ``gear`` (0 = first). [m s^-1]"""
    return road_speed_from_engine_speed(p.rev_limit, gear_ratio(p, tab, gear), p.wheel_radius)


@register_jitable
def at_rev_limit(p, engine_speed):
    """Whether the engine is at the rev limit (within :data:`REV_LIMIT_TOL` below it)."""
    return engine_speed >= p.rev_limit * (1.0 - REV_LIMIT_TOL)


@register_jitable
def past_rev_limit(p, engine_speed):
    """Whether an engine speed is above the rev limit by more than :data:`REV_LIMIT_TOL`."""
    return engine_speed > p.rev_limit * (1.0 + REV_LIMIT_TOL)


@register_jitable
def below_idle(p, engine_speed, gear):
    """Whether the engine would turn below idle in ``gear`` (never in first, whose clutch
    slips)."""
    return gear > 0 and engine_speed < p.idle


@register_jitable
def limiter_torque(p, tab, engine_speed):
    """Full-load torque at an engine speed, the engine held at the rev limit once it reaches
    it (the limiter keeps it there: the lap simulation caps the road speed). [N m]"""
    return full_load_torque(p, tab, min(engine_speed, p.rev_limit))


@register_jitable(inline="always")
def gear_force(p, tab, speed, gear):
    """Full-load drive force in ``gear`` (0 = first) at a road speed. [N]

    The engine turns at the road speed through the gear, held at the launch speed in first
    gear (clutch slip); no force at or above the rev limit, or below idle in the other gears.
    ``p`` and ``tab`` are the car's :class:`~lapsim.vehicle.params.VehicleParams` and flat
    table (:mod:`lapsim.vehicle.table`).
    """
    ratio = gear_ratio(p, tab, gear)
    w = engine_speed_from_road_speed(speed, ratio, p.wheel_radius)
    if at_rev_limit(p, w) or below_idle(p, w, gear):
        return 0.0
    torque = full_load_torque(p, tab, clutch_slip(p, w, gear))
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


def drive_force_envelope(p, tab, step: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Full-load drive force in the best gear against road speed, 0 to the top speed.

    In each gear the force of :func:`gear_force`, with the engine held at the rev limit once it
    reaches it (as the lap simulation drives there, :func:`limiter_torque`); the upper envelope
    over the gears, the force of a powertrain that shifts without losing time.

    Parameters
    ----------
    p, tab : VehicleParams, ndarray
        The car's numbers and flat table (:func:`lapsim.vehicle.params.pack_vehicle`).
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
        for g in range(p.layout.n_gears):
            ratio = gear_ratio(p, tab, g)
            w = engine_speed_from_road_speed(v, ratio, p.wheel_radius)
            if past_rev_limit(p, w) or below_idle(p, w, g):
                continue
            torque = limiter_torque(p, tab, clutch_slip(p, w, g))
            best = max(best, wheel_force(torque, ratio, p.efficiency, p.wheel_radius))
        force[i] = best
    return speed, force
