"""The car's limits at one point of a line: the cornering speed bound, the largest brake force
and the largest drive force.

A quasi-steady four-wheel model, built from the formulas of :mod:`lapsim.vehicle` (the optimal
control's point-mass model states the same physics as constraints):

* wheel loads from weight, downforce, longitudinal and lateral load transfer
  (:func:`~lapsim.vehicle.loads.wheel_loads`), load-sensitive tyres
  (:func:`~lapsim.vehicle.tire.tire_grip_bounded`);
* each axle gives the share of the lateral force that balances the yaw moment
  (:func:`~lapsim.vehicle.loads.lateral_force_split`), so the axle that saturates first sets
  the cornering limit;
* the friction ellipse per axle: an axle using the share ``u`` of its lateral capacity has
  ``sqrt(1 - u^2)`` of each wheel's longitudinal capacity left;
* brake and drive forces are shared by fixed wheel shares (brake bias, equal left and right;
  :mod:`lapsim.vehicle.brakes`, :mod:`lapsim.vehicle.powertrain`), so the first wheel to reach
  its limit sets the force; the longitudinal load transfer of that force is part of the solve.

Compiled ``nogil`` with numba; ``p`` and ``t`` are the car's
:class:`~lapsim.vehicle.params.VehicleParams` and :class:`~lapsim.vehicle.params.VehicleTables`.
"""

from __future__ import annotations

import math

import numpy as np

from lapsim._jit import njit
from lapsim.vehicle.brakes import brake_wheel_shares
from lapsim.vehicle.loads import lateral_force_split, resistance, wheel_loads
from lapsim.vehicle.powertrain import drive_wheel_shares
from lapsim.vehicle.tire import (
    ellipse_factor,
    grip_factor,
    rolling_resistance,
    slip_drag,
    tire_grip_bounded,
    uniform_lookup,
)

#: Regula falsi steps at most for a brake or drive force limit, and their relative tolerance.
FORCE_ITERATIONS = 60
FORCE_TOL = 1e-11


@njit(cache=True, nogil=True)
def speed_grip(t, speed):
    """Grip factors of the front and of the rear tyres at ``speed`` (the pressure/speed
    response surface at each axle's pressure): ``(front, rear)``. [-]"""
    return (
        grip_factor(speed, t.grip_speed, t.grip_value),
        grip_factor(speed, t.grip_speed, t.grip_value_rear),
    )


@njit(cache=True, nogil=True)
def _axle_capacities(p, fl, fr, rl, rr, gfac):
    """Lateral capacity of the front and of the rear axle from the four wheel loads and the
    axles' grip factors ``gfac = (front, rear)``. [N]"""
    mu_f = p.mu_lat * gfac[0]
    mu_r = p.mu_lat * gfac[1]
    cap_f = tire_grip_bounded(mu_f, fl, p.load_ref, p.load_sens_lat) + tire_grip_bounded(
        mu_f, fr, p.load_ref, p.load_sens_lat
    )
    cap_r = tire_grip_bounded(mu_r, rl, p.load_ref, p.load_sens_lat) + tire_grip_bounded(
        mu_r, rr, p.load_ref, p.load_sens_lat
    )
    return cap_f, cap_r


@njit(cache=True, nogil=True)
def axle_lateral_margins(p, speed, accel_long, accel_lat, gfac):
    """Lateral capacity minus the lateral force needed, of the front and of the rear axle. [N]

    ``accel_lat`` is the magnitude of the lateral acceleration (left wheels inner).
    """
    fl, fr, rl, rr = wheel_loads(p, speed, accel_long, accel_lat)
    cap_f, cap_r = _axle_capacities(p, fl, fr, rl, rr, gfac)
    need_f, need_r = lateral_force_split(p, p.mass * accel_lat)
    return cap_f - need_f, cap_r - need_r


@njit(cache=True, nogil=True)
def _axle_usage(need, margin):
    """Share of an axle's lateral capacity used, from the force needed and the margin. [-]"""
    cap = need + margin
    if cap <= 0.0:
        return 1.0
    return need / cap


@njit(cache=True, nogil=True)
def axle_slip(t, usage):
    """Slip angle of an axle's tyres when they give the share ``usage`` of their peak lateral
    force (0 for a car without a slip model). [rad]"""
    table = t.slip_angle
    return uniform_lookup(min(usage, 1.0), 1.0 / (table.shape[0] - 1), table)


@njit(cache=True, nogil=True)
def cornering_resistance(p, t, speed, curvature, gfac):
    """Drag, rolling resistance and the slip drag of the tyres in a steady corner. [N]

    The slip drag (:func:`~lapsim.vehicle.tire.slip_drag`) of each axle at the slip angle its
    share of the lateral force needs (the wheel loads without longitudinal transfer).
    """
    res = resistance(p, speed)
    accel_lat = speed * speed * abs(curvature)
    if accel_lat <= 0.0 or t.slip_angle[t.slip_angle.shape[0] - 1] <= 0.0:
        return res
    margin_f, margin_r = axle_lateral_margins(p, speed, 0.0, accel_lat, gfac)
    need_f, need_r = lateral_force_split(p, p.mass * accel_lat)
    slip_f = axle_slip(t, _axle_usage(need_f, margin_f))
    slip_r = axle_slip(t, _axle_usage(need_r, margin_r))
    return res + slip_drag(need_f, slip_f) + slip_drag(need_r, slip_r)


@njit(cache=True, nogil=True)
def cornering_margin(p, t, speed_sq, curvature_abs):
    """Margin of the tyres nearest their limit on a curvature at speed^2 ``speed_sq``. [N]

    The car coasts: no drive or brake force, decelerated by drag, rolling and slip resistance
    (whose load transfer moves load to the front). The smaller of the axles' lateral margins:
    zero at the highest speed the car can take the curvature at. (The rolling resistance
    uses a little of each tyre's ellipse too; it moves the limit by about (c_rr / mu)^2 / 2,
    1e-4, and is left out here, where the solve runs most often.)
    """
    speed = math.sqrt(speed_sq)
    gfac = speed_grip(t, speed)
    accel_lat = speed_sq * curvature_abs
    res = cornering_resistance(p, t, speed, curvature_abs, gfac)
    front, rear = axle_lateral_margins(p, speed, -res / p.mass, accel_lat, gfac)
    return min(front, rear)


@njit(cache=True, nogil=True)
def _solve_bound(p, t, ka, hi, u0):
    """Root in u = v^2 of the cornering margin on (0, hi), from the first guess u0."""
    tol_force = 1e-9 * p.mass * p.gravity
    lo = 0.0
    if not (0.0 < u0 < hi):
        u0 = 0.5 * hi
    f0 = cornering_margin(p, t, u0, ka)
    if abs(f0) <= tol_force:
        return u0
    if f0 > 0.0:
        lo = u0
    else:
        hi = u0
    u1 = u0 * (1.0 - 1e-4) if f0 < 0.0 else min(u0 * (1.0 + 1e-4), 0.5 * (u0 + hi))
    f1 = cornering_margin(p, t, u1, ka)
    for _ in range(60):
        if f1 >= 0.0:
            lo = max(lo, u1)
        else:
            hi = min(hi, u1)
        if abs(f1) <= tol_force or abs(u1 - u0) <= 1e-11 * u1 or hi - lo <= 1e-11 * hi:
            break
        u2 = u1 - f1 * (u1 - u0) / (f1 - f0) if f1 != f0 else 0.5 * (lo + hi)
        if not (lo <= u2 <= hi):
            u2 = 0.5 * (lo + hi)
        u0, f0 = u1, f1
        u1 = u2
        f1 = cornering_margin(p, t, u1, ka)
    # converged from either side (to ~1e-11 relative in v^2) or bracketed to that width
    if f1 >= 0.0 or abs(f1) <= tol_force or abs(u1 - u0) <= 1e-11 * u1:
        return u1
    return lo


@njit(cache=True, nogil=True)
def _linear_guess(p, t, ka):
    """Bound in v^2 for constant friction with downforce and no load transfer. [m^2 s^-2]"""
    mu = p.mu_lat * min(speed_grip(t, 0.0))
    denom = p.mass * ka - mu * 0.5 * p.air_density * p.lift_area
    return mu * p.mass * p.gravity / denom if denom > 0.0 else -1.0


@njit(cache=True, nogil=True)
def _capped_curvature(p, t):
    """Largest |kappa| on which the car can still corner at its top speed. [1/m]"""
    hi_u = p.speed_cap * p.speed_cap
    lo = 0.0
    hi = 1.0
    if cornering_margin(p, t, hi_u, hi) >= 0.0:
        return hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if cornering_margin(p, t, hi_u, mid) >= 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return lo


@njit(cache=True, nogil=True)
def speed_bound(p, t, curvature):
    """Vehicle-dynamics speed bound at every point of a path, capped at the top speed. [m s^-1]

    Solves ``cornering_margin(v^2, |kappa|) = 0`` for u = v^2 by a safeguarded secant method on
    [0, cap^2]; the margin at top speed falls with |kappa|, so one threshold decides which
    points are capped, and each solve starts from the neighbour's solution scaled by the
    curvature ratio. With no aero and constant friction the root is sqrt(mu g / |kappa|).
    """
    n = curvature.shape[0]
    out = np.empty(n)
    cap = p.speed_cap
    hi = cap * cap
    # with positive load sensitivity the margin need not fall with |kappa|: check every point
    ka_cap = _capped_curvature(p, t) if p.load_sens_lat <= 0.0 else 0.0
    prev_u = -1.0
    prev_ka = 0.0
    for i in range(n):
        ka = abs(curvature[i])
        if ka < 1e-12 or ka <= ka_cap:
            out[i] = cap
            prev_u = -1.0
            continue
        if hi > 0.0 and cornering_margin(p, t, hi, ka) >= 0.0:
            out[i] = cap
            prev_u = -1.0
            continue
        guess = prev_u * prev_ka / ka if prev_u > 0.0 else _linear_guess(p, t, ka)
        u = _solve_bound(p, t, ka, hi, guess)
        out[i] = math.sqrt(u)
        prev_u = u
        prev_ka = ka
    return out


@njit(cache=True, nogil=True)
def _force_slack(p, speed, accel_lat, gfac, share_f, share_r, sign, res, force):
    """The smallest, over the wheels that carry a share of ``force``, of the longitudinal
    force a wheel can still give (its axle's ellipse factor times its grip, with the rolling
    resistance) less its share of ``force``, with the load transfer of ``force``. [N]"""
    mass = p.mass
    fl, fr, rl, rr = wheel_loads(p, speed, (sign * force - res) / mass, accel_lat)
    mu_xf = p.mu_long * gfac[0]
    mu_xr = p.mu_long * gfac[1]
    need_f, need_r = lateral_force_split(p, mass * accel_lat)
    cap_f, cap_r = _axle_capacities(p, fl, fr, rl, rr, gfac)
    e_f = ellipse_factor(_axle_usage(need_f, cap_f - need_f))
    e_r = ellipse_factor(_axle_usage(need_r, cap_r - need_r))
    slack = np.inf
    for w in range(4):
        front = w < 2
        share = share_f if front else share_r
        if share <= 0.0:
            continue
        z = (fl if w == 0 else fr) if front else (rl if w == 2 else rr)
        mu_x = mu_xf if front else mu_xr
        grip = (e_f if front else e_r) * tire_grip_bounded(mu_x, z, p.load_ref, p.load_sens_long)
        # the tyre's rolling resistance is longitudinal force too: it adds to a brake force
        # and takes from a drive force
        value = grip + sign * rolling_resistance(p.rolling, max(z, 0.0))
        slack = min(slack, value - share * force)
    return slack


@njit(cache=True, nogil=True)
def _wheel_force_limit(p, speed, accel_lat, gfac, share_f, share_r, sign, res, cap):
    """Largest total force shared by fixed wheel shares before a wheel reaches its limit. [N]

    ``sign`` is -1 for a brake force (the car decelerates by (F + R) / m) and +1 for a drive
    force (accelerates by (F - R) / m); ``share_f`` and ``share_r`` are the shares of each front
    and each rear wheel, ``cap`` the largest force wanted. The root of :func:`_force_slack`
    (which falls with F: each wheel's share grows faster than the grip the load transfer
    brings it), bracketed from F = 0 and found by the Illinois variant of regula falsi.
    """
    lo = 0.0
    f_lo = _force_slack(p, speed, accel_lat, gfac, share_f, share_r, sign, res, lo)
    if f_lo <= 0.0:
        return 0.0
    # bracket: a first estimate from the slack at F = 0, then doubling
    hi = f_lo / max(share_f, share_r)
    if hi > cap:
        hi = cap
    f_hi = _force_slack(p, speed, accel_lat, gfac, share_f, share_r, sign, res, hi)
    doublings = 0
    while f_hi > 0.0:
        if hi >= cap:
            return cap
        lo, f_lo = hi, f_hi
        hi = min(2.0 * hi, cap)
        f_hi = _force_slack(p, speed, accel_lat, gfac, share_f, share_r, sign, res, hi)
        doublings += 1
        if doublings > 60:
            return hi
    tol = FORCE_TOL * max(hi, p.mass)
    tol_force = FORCE_TOL * p.mass * p.gravity  # a slack this small is the limit [N]
    side = 0
    for _ in range(FORCE_ITERATIONS):
        mid = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f_mid = _force_slack(p, speed, accel_lat, gfac, share_f, share_r, sign, res, mid)
        if abs(f_mid) <= tol_force:
            return mid
        if f_mid > 0.0:
            lo, f_lo = mid, f_mid
            if side == 1:
                f_hi *= 0.5
            side = 1
        else:
            hi, f_hi = mid, f_mid
            if side == -1:
                f_lo *= 0.5
            side = -1
        if hi - lo <= tol:
            break
    return lo


@njit(cache=True, nogil=True)
def brake_capacity(p, speed, curvature, gfac, res):
    """Largest brake force: the brake system, and the first wheel to lock with the bias, the
    load transfer of braking and the friction ellipse of its axle. [N]

    ``res`` is the resistance that decelerates the car besides the brakes
    (:func:`cornering_resistance`). [N]
    """
    share_f, share_r = brake_wheel_shares(p)
    return _wheel_force_limit(
        p, speed, speed * speed * abs(curvature), gfac, share_f, share_r, -1.0, res, p.brake_force
    )


@njit(cache=True, nogil=True)
def traction_capacity(p, speed, curvature, gfac, res):
    """Largest drive force before a driven wheel spins: equal left and right, the load transfer
    of accelerating and the friction ellipse of its axle. [N]

    ``res`` is the resistance the drive force works against (:func:`cornering_resistance`). [N]
    """
    share_f, share_r = drive_wheel_shares(p)
    return _wheel_force_limit(
        p, speed, speed * speed * abs(curvature), gfac, share_f, share_r, 1.0, res, np.inf
    )


@njit(cache=True, nogil=True)
def traction_allows(p, speed, curvature, gfac, res, force):
    """Whether the driven wheels can put down the drive ``force`` (at most the
    :func:`traction_capacity`) against the resistance ``res``."""
    share_f, share_r = drive_wheel_shares(p)
    return (
        _force_slack(
            p, speed, speed * speed * abs(curvature), gfac, share_f, share_r, 1.0, res, force
        )
        >= 0.0
    )
