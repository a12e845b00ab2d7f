"""The car's limits at one point: the cornering speed bound, the largest brake force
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

These are the exact limits, each solved to about 1e-11: the lap simulation reads them from the
car's limit envelope (:mod:`lapsim.vehicle.envelope`), tabulated once per car from these
functions. Compiled ``nogil`` with numba; ``p`` and ``tab`` are the car's
:class:`~lapsim.vehicle.params.VehicleParams` and flat table (:mod:`lapsim.vehicle.table`).
"""

from __future__ import annotations

import math

import numpy as np

from lapsim._jit import njit
from lapsim.vehicle.brakes import brake_wheel_shares
from lapsim.vehicle.loads import lateral_force_split, resistance, wheel_loads
from lapsim.vehicle.powertrain import drive_wheel_shares
from lapsim.vehicle.table import slip_angle, speed_grip
from lapsim.vehicle.tire import ellipse_factor, rolling_resistance, slip_drag, tire_grip_bounded

#: Regula falsi steps at most for a brake or drive force limit, and their relative tolerance.
FORCE_ITERATIONS = 60
FORCE_TOL = 1e-11


@njit(cache=True, nogil=True, _nrt=False)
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


@njit(cache=True, nogil=True, _nrt=False)
def axle_lateral_margins(p, speed, accel_long, accel_lat, gfac):
    """Lateral capacity minus the lateral force needed, of the front and of the rear axle. [N]

    ``accel_lat`` is the magnitude of the lateral acceleration (left wheels inner).
    """
    fl, fr, rl, rr = wheel_loads(p, speed, accel_long, accel_lat)
    cap_f, cap_r = _axle_capacities(p, fl, fr, rl, rr, gfac)
    need_f, need_r = lateral_force_split(p, p.mass * accel_lat)
    return cap_f - need_f, cap_r - need_r


@njit(cache=True, nogil=True, _nrt=False)
def _axle_usage(need, margin):
    """Share of an axle's lateral capacity used, from the force needed and the margin. [-]"""
    cap = need + margin
    if cap <= 0.0:
        return 1.0
    return need / cap


@njit(cache=True, nogil=True, _nrt=False)
def cornering_resistance(p, tab, speed, accel_lat, gfac):
    """Drag, rolling resistance and the slip drag of the tyres in a steady corner. [N]

    ``accel_lat`` is the magnitude of the lateral acceleration [m s^-2]. The slip drag
    (:func:`~lapsim.vehicle.tire.slip_drag`) of each axle at the slip angle its share of the
    lateral force needs (the wheel loads without longitudinal transfer); none for a car
    without a slip model.
    """
    res = resistance(p, speed)
    if accel_lat <= 0.0 or not p.layout.has_slip:
        return res
    margin_f, margin_r = axle_lateral_margins(p, speed, 0.0, accel_lat, gfac)
    need_f, need_r = lateral_force_split(p, p.mass * accel_lat)
    slip_f = slip_angle(p, tab, _axle_usage(need_f, margin_f))
    slip_r = slip_angle(p, tab, _axle_usage(need_r, margin_r))
    return res + slip_drag(need_f, slip_f) + slip_drag(need_r, slip_r)


@njit(cache=True, nogil=True, _nrt=False)
def cornering_margin(p, tab, speed, accel_lat):
    """Margin of the tyres nearest their limit at ``speed`` with the lateral acceleration
    ``accel_lat`` (magnitude). [N]

    The car coasts: no drive or brake force, decelerated by drag, rolling and slip resistance
    (whose load transfer moves load to the front). The smaller of the axles' lateral margins:
    zero at the limit. (The rolling resistance uses a little of each tyre's ellipse too; it
    moves the limit by about (c_rr / mu)^2 / 2, 1e-4, and is left out here.)
    """
    gfac = speed_grip(p, tab, speed)
    res = cornering_resistance(p, tab, speed, accel_lat, gfac)
    front, rear = axle_lateral_margins(p, speed, -res / p.mass, accel_lat, gfac)
    return min(front, rear)


@njit(cache=True, nogil=True, _nrt=False)
def _margin_at(p, tab, fixed, x, in_speed):
    """:func:`cornering_margin` at u = v^2 ``x`` on the curvature ``fixed`` (``in_speed``), or
    at the lateral acceleration ``x`` at the speed ``fixed``. [N]"""
    if in_speed:
        return cornering_margin(p, tab, math.sqrt(x), x * fixed)
    return cornering_margin(p, tab, fixed, x)


@njit(cache=True, nogil=True, _nrt=False)
def _secant_root(p, tab, fixed, lo, hi, x0, in_speed):
    """Root of the cornering margin on (lo, hi) from the first guess ``x0`` by a safeguarded
    secant method: in u = v^2 at the curvature ``fixed`` (``in_speed``), or in the lateral
    acceleration at the speed ``fixed``. The margin falls with either. Returns the largest
    point found with a margin >= 0 within 1e-11 relative of the root."""
    tol_force = 1e-9 * p.mass * p.gravity
    if not (lo < x0 < hi):
        x0 = 0.5 * (lo + hi)
    f0 = _margin_at(p, tab, fixed, x0, in_speed)
    if abs(f0) <= tol_force:
        return x0
    if f0 > 0.0:
        lo = x0
    else:
        hi = x0
    x1 = x0 * (1.0 - 1e-4) if f0 < 0.0 else min(x0 * (1.0 + 1e-4), 0.5 * (x0 + hi))
    f1 = _margin_at(p, tab, fixed, x1, in_speed)
    for _ in range(60):
        if f1 >= 0.0:
            lo = max(lo, x1)
        else:
            hi = min(hi, x1)
        if abs(f1) <= tol_force or abs(x1 - x0) <= 1e-11 * x1 or hi - lo <= 1e-11 * hi:
            break
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0) if f1 != f0 else 0.5 * (lo + hi)
        if not (lo <= x2 <= hi):
            x2 = 0.5 * (lo + hi)
        x0, f0 = x1, f1
        x1 = x2
        f1 = _margin_at(p, tab, fixed, x1, in_speed)
    # converged from either side (to ~1e-11 relative) or bracketed to that width
    if f1 >= 0.0 or abs(f1) <= tol_force or abs(x1 - x0) <= 1e-11 * x1:
        return x1
    return lo


@njit(cache=True, nogil=True, _nrt=False)
def _linear_guess(p, tab, curvature_abs):
    """Bound in v^2 for constant friction with downforce and no load transfer. [m^2 s^-2]"""
    mu = p.mu_lat * min(speed_grip(p, tab, 0.0))
    denom = p.mass * curvature_abs - mu * 0.5 * p.air_density * p.lift_area
    return mu * p.mass * p.gravity / denom if denom > 0.0 else -1.0


@njit(cache=True, nogil=True, _nrt=False)
def speed_bound_at(p, tab, curvature_abs, guess):
    """Highest speed at which the car can take the curvature ``curvature_abs`` (> 0) while
    coasting, at most its top speed: the root of :func:`cornering_margin` in v^2. ``guess`` a
    first guess of v^2 (<= 0: none). [m s^-1]"""
    cap = p.speed_cap
    hi = cap * cap
    if hi > 0.0 and cornering_margin(p, tab, cap, hi * curvature_abs) >= 0.0:
        return cap
    u0 = guess if guess > 0.0 else _linear_guess(p, tab, curvature_abs)
    return math.sqrt(_secant_root(p, tab, curvature_abs, 0.0, hi, u0, True))


@njit(cache=True, nogil=True, _nrt=False)
def accel_lat_limit(p, tab, speed, guess):
    """Largest lateral acceleration the car can hold at ``speed`` while coasting: the root of
    :func:`cornering_margin` in the lateral acceleration. ``guess`` a first guess (<= 0:
    none). [m s^-2]"""
    hi = 4.0 * p.mu_lat * p.gravity
    while cornering_margin(p, tab, speed, hi) > 0.0:
        hi *= 2.0
    a0 = guess if guess > 0.0 else 0.5 * hi
    return _secant_root(p, tab, speed, 0.0, hi, a0, False)


@njit(cache=True, nogil=True, _nrt=False)
def capped_curvature(p, tab):
    """Largest |kappa| on which the car can still corner at its top speed (the margin at top
    speed falls with |kappa| unless the load sensitivity is positive). [1/m]"""
    cap = p.speed_cap
    hi_u = cap * cap
    lo = 0.0
    hi = 1.0
    if cornering_margin(p, tab, cap, hi_u * hi) >= 0.0:
        return hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if cornering_margin(p, tab, cap, hi_u * mid) >= 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return lo


#: Codes of the axles for :func:`axle_force_limit`.
FRONT = 0
REAR = 1


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, force):
    """The smaller, over the two wheels of ``axle``, of the longitudinal force a wheel can
    still give (its axle's ellipse factor times its grip, with the rolling resistance) less
    its ``share`` of ``force``, with the load transfer of ``force``. [N]"""
    mass = p.mass
    fl, fr, rl, rr = wheel_loads(p, speed, (sign * force - res) / mass, accel_lat)
    need_f, need_r = lateral_force_split(p, mass * accel_lat)
    if axle == FRONT:
        z_a, z_b, need, g = fl, fr, need_f, gfac[0]
    else:
        z_a, z_b, need, g = rl, rr, need_r, gfac[1]
    mu_y = p.mu_lat * g
    cap = tire_grip_bounded(mu_y, z_a, p.load_ref, p.load_sens_lat) + tire_grip_bounded(
        mu_y, z_b, p.load_ref, p.load_sens_lat
    )
    e = ellipse_factor(_axle_usage(need, cap - need))
    mu_x = p.mu_long * g
    slack = np.inf
    for z in (z_a, z_b):
        grip = e * tire_grip_bounded(mu_x, z, p.load_ref, p.load_sens_long)
        # the tyre's rolling resistance is longitudinal force too: it adds to a brake force
        # and takes from a drive force
        value = grip + sign * rolling_resistance(p.rolling, max(z, 0.0))
        slack = min(slack, value - share * force)
    return slack


@njit(cache=True, nogil=True, _nrt=False)
def _bracketed_root(p, speed, accel_lat, gfac, axle, share, sign, res, cap, lo, f_lo):
    """The root of :func:`_axle_slack` above ``lo`` (whose slack ``f_lo`` > 0), at most
    ``cap``: bracketed by doubling from a first estimate, then found by the Illinois variant
    of regula falsi. [N]"""
    hi = f_lo / share if lo <= 0.0 else 2.0 * lo
    if hi > cap:
        hi = cap
    f_hi = _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, hi)
    doublings = 0
    while f_hi > 0.0:
        if hi >= cap:
            return cap
        lo, f_lo = hi, f_hi
        hi = min(2.0 * hi, cap)
        f_hi = _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, hi)
        doublings += 1
        if doublings > 60:
            return hi
    tol = FORCE_TOL * max(hi, p.mass)
    tol_force = FORCE_TOL * p.mass * p.gravity  # a slack this small is the limit [N]
    side = 0
    for _ in range(FORCE_ITERATIONS):
        if hi - lo <= tol:
            break
        mid = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f_mid = _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, mid)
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
    return lo


@njit(cache=True, nogil=True, _nrt=False)
def axle_force_limit(p, speed, accel_lat, gfac, axle, share, sign, res, cap, guess):
    """Largest total force, shared ``share`` on each wheel of ``axle`` (FRONT or REAR), before
    one of its two wheels reaches its limit, at most ``cap``. [N]

    ``sign`` is -1 for a brake force (the car decelerates by (F + R) / m) and +1 for a drive
    force (accelerates by (F - R) / m). The root of :func:`_axle_slack` (which falls with F:
    each wheel's share grows faster than the grip the load transfer brings it), to about
    1e-11: by the secant method from ``guess`` if it is > 0 (a nearby point's root), falling
    back to a bracket from F = 0 (:func:`_bracketed_root`).
    """
    if share <= 0.0:
        return cap
    f_zero = _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, 0.0)
    if f_zero <= 0.0:
        return 0.0
    tol_force = FORCE_TOL * p.mass * p.gravity
    if guess > 0.0:
        x0 = min(guess, cap)
        f0 = _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, x0)
        if x0 >= cap and f0 >= 0.0:
            return cap
        x1 = x0 * (1.0 - 1e-6) if f0 < 0.0 else min(x0 * (1.0 + 1e-6), cap)
        f1 = _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, x1)
        for _ in range(12):
            if abs(f1) <= tol_force or abs(x1 - x0) <= FORCE_TOL * x1:
                if f1 >= -tol_force:
                    return x1
                break
            if f1 == f0:
                break
            x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
            if not (0.0 < x2 < 4.0 * x1):
                break
            x0, f0 = x1, f1
            x1 = min(x2, cap)
            f1 = _axle_slack(p, speed, accel_lat, gfac, axle, share, sign, res, x1)
    return _bracketed_root(p, speed, accel_lat, gfac, axle, share, sign, res, cap, 0.0, f_zero)


@njit(cache=True, nogil=True, _nrt=False)
def brake_capacity(p, speed, accel_lat, gfac, res):
    """Largest brake force at ``speed`` with the lateral acceleration ``accel_lat``
    (magnitude): the brake system, and the first wheel to lock with the bias, the load
    transfer of braking and the friction ellipse of its axle. [N]

    ``res`` is the resistance that decelerates the car besides the brakes
    (:func:`cornering_resistance`). [N]
    """
    share_f, share_r = brake_wheel_shares(p)
    cap = p.brake_force
    front = axle_force_limit(p, speed, accel_lat, gfac, FRONT, share_f, -1.0, res, cap, -1.0)
    rear = axle_force_limit(p, speed, accel_lat, gfac, REAR, share_r, -1.0, res, cap, -1.0)
    return min(front, rear)


@njit(cache=True, nogil=True, _nrt=False)
def traction_capacity(p, speed, accel_lat, gfac, res):
    """Largest drive force at ``speed`` with the lateral acceleration ``accel_lat``
    (magnitude) before a driven wheel spins: equal left and right, the load transfer of
    accelerating and the friction ellipse of its axle. [N]

    ``res`` is the resistance the drive force works against (:func:`cornering_resistance`). [N]
    """
    share_f, share_r = drive_wheel_shares(p)
    front = axle_force_limit(p, speed, accel_lat, gfac, FRONT, share_f, 1.0, res, np.inf, -1.0)
    rear = axle_force_limit(p, speed, accel_lat, gfac, REAR, share_r, 1.0, res, np.inf, -1.0)
    return min(front, rear)
