"""Engine and driveline: engine speed, torque at the wheels, and the best gear.

All engine speeds are in rad/s (the command line and the files show rpm).

References
----------
T. D. Gillespie, *Fundamentals of Vehicle Dynamics*, SAE, 1992, ch. 2 (tractive effort from the
torque curve, gearing and driveline efficiency).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True, inline="always")
def traction_limit(driven, mu_front, mu_rear, load_front, load_rear, resistance, h_over_l):
    """Largest drive force the driven axle can put down, with longitudinal load transfer.

    Accelerating moves ``(F - R) h / L`` from the front to the rear axle (``R`` drag plus rolling
    resistance): a rear-driven car gains grip as it pulls, a front-driven one loses it; with all
    wheels driven the sum of both axles' friction holds.

    Parameters
    ----------
    driven : int
        0 front, 1 rear, 2 all wheels.
    mu_front, mu_rear : float
        Longitudinal friction left on each axle (after the friction ellipse). [-]
    load_front, load_rear : float
        Axle loads before the load transfer (weight and downforce). [N]
    resistance : float
        Drag plus rolling resistance. [N]
    h_over_l : float
        Centre-of-gravity height over wheelbase. [-]

    Returns
    -------
    float
        Drive force, >= 0. [N]

    >>> round(traction_limit(1, 1.0, 1.0, 5000.0, 5000.0, 0.0, 0.2), 1)
    6250.0
    """
    total = mu_front * load_front + mu_rear * load_rear
    if driven == 2:
        return total
    if driven == 1:
        # F <= mu_r (Fz_r + (F - R) h/L)
        denom = 1.0 - mu_rear * h_over_l
        if denom <= 0.0:
            return total
        return max(min(mu_rear * (load_rear - resistance * h_over_l) / denom, total), 0.0)
    # front: F <= mu_f (Fz_f - (F - R) h/L)
    return max(min(mu_front * (load_front + resistance * h_over_l) / (1.0 + mu_front * h_over_l),
                   total), 0.0)
