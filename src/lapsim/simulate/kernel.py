"""Compiled core of the lap simulation: speed bound, backward (braking) and forward passes.

Everything here is numba-compiled and works on a flat parameter vector (see
:mod:`lapsim.simulate.params` for its layout and how a :class:`~lapsim.vehicle.config.Vehicle`
is packed into it) so that one lap of a 6 km circuit at 1 m step takes about a millisecond.
The functions are compiled ``nogil`` (they touch no Python object), so laps simulated in
several threads run in parallel (the ``gates`` optimizer runs its starts so).

The method is the classic quasi-steady-state one (e.g. OptimumLap, OpenLAP; see
D. Brayshaw and M. Harrison, "A quasi steady state approach to race car lap simulation in order
to understand the effects of racing line and centre of gravity location", Proc. IMechE D 219,
2005):

1. the *vehicle-dynamics speed bound* at every point: the highest steady speed at which the
   lateral capacity of the tires (with downforce, lateral load transfer, load-sensitive and
   speed-dependent friction) equals ``m v^2 |kappa|``, solved as a fixed point because the
   capacity depends on the speed;
2. a backward pass from the slowest point: the fastest speed from which the car can still brake
   down to every later bound, with the brake force limited by the brakes, by front or rear
   lock-up under longitudinal load transfer, and by the friction ellipse;
3. a forward pass stepped in time with the powertrain state: gear, shifts in progress (no drive
   torque), engine speed, throttle, delivered torque with a first-order lag on build-up, the rev
   limit, and traction limited by the driven axle with longitudinal load transfer.  The speed
   is the smaller of what the car can reach and the backward profile, so it never exceeds the
   bound.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from lapsim.vehicle.aero import downforce, drag_force
from lapsim.vehicle.brakes import brake_force_limit
from lapsim.vehicle.powertrain import (
    engine_speed_from_road_speed,
    engine_torque,
    traction_limit,
    wheel_force,
)
from lapsim.vehicle.tire import ellipse_factor

# Layout of the parameter vector (all SI).
P_MASS = 0
P_GRAVITY = 1
P_WHEELBASE = 2
P_CG_HEIGHT = 3
P_WEIGHT_FRONT = 4
P_TRACK_FRONT = 5
P_TRACK_REAR = 6
P_ROLL_FRONT = 7
P_DRAG_AREA = 8
P_LIFT_AREA = 9
P_AERO_FRONT = 10
P_AIR_DENSITY = 11
P_WHEEL_RADIUS = 12
P_MU_LONG = 13
P_MU_LAT = 14
P_LOAD_REF = 15
P_LOAD_SENS = 16
P_ROLLING = 17
P_IDLE = 18
P_REV_LIMIT = 19
P_THROTTLE_TAU = 20
P_LAUNCH = 21
P_EFFICIENCY = 22
P_SHIFT_TIME = 23
P_DRIVEN = 24  # 0 front, 1 rear, 2 all
P_BRAKE_FORCE = 25
P_BRAKE_FRONT = 26
P_SPEED_CAP = 27
P_GEAR_HOLD = 28
P_GEAR_HYSTERESIS = 29
# derived, precomputed by the packer so that the hot loops do not divide
P_INV_LOAD_REF = 30  # 1 / load_ref [1/N]
P_H_OVER_L = 31  # cg_height / wheelbase [-]
P_ROLL_ARM_FRONT = 32  # cg_height * roll share front / track front [-]
P_ROLL_ARM_REAR = 33  # cg_height * roll share rear / track rear [-]
P_LOAD_SENS_LONG = 34  # load sensitivity of the longitudinal friction [-]
N_PARAMS = 35

# Codes of what limits the car at a point (see lapsim.simulate.result.LIMIT_NAMES).
LIMIT_CORNERING = 0
LIMIT_TRACTION = 1
LIMIT_POWER = 2
LIMIT_REV = 3
LIMIT_BRAKING = 4
LIMIT_SHIFT = 5

DRIVEN_FRONT = 0
DRIVEN_REAR = 1
DRIVEN_ALL = 2

STATUS_OK = 0
STATUS_STALLED = 1
STATUS_NOT_PERIODIC = 2

#: A down-shift must leave the engine at most this share of the rev limit, so that a short
#: lift does not end in an up-shift at the limiter moments later. [-]
DOWNSHIFT_REV_SHARE = 0.95

#: No up-shift when the car must brake within this many shift distances (v * shift time):
#: the shift would cost its time without drive and gain nothing after it. [-]
UPSHIFT_LOOKAHEAD = 2.0

#: Forward passes at most for the flying lap's start speed to repeat.
MAX_FLYING_PASSES = 12


@njit(cache=True, nogil=True)
def grip_factor(speed, grip_speed, grip_value):
    """Pressure/speed friction factor at a speed from the sampled response surface. [-]

    ``grip_speed`` is a uniform grid starting at 0 (see :mod:`lapsim.simulate.params`); beyond
    its ends the end values hold.
    """
    step = grip_speed[1] - grip_speed[0]
    pos = speed / step
    if pos <= 0.0:
        return grip_value[0]
    i = int(pos)
    if i >= grip_value.shape[0] - 1:
        return grip_value[grip_value.shape[0] - 1]
    frac = pos - i
    return grip_value[i] + frac * (grip_value[i + 1] - grip_value[i])


@njit(cache=True, nogil=True)
def axle_loads(p, speed):
    """Front and rear axle loads from weight and downforce, without load transfer. [N]"""
    weight = p[P_MASS] * p[P_GRAVITY]
    lift = downforce(speed, p[P_LIFT_AREA], p[P_AIR_DENSITY])
    front = weight * p[P_WEIGHT_FRONT] + lift * p[P_AERO_FRONT]
    rear = weight * (1.0 - p[P_WEIGHT_FRONT]) + lift * (1.0 - p[P_AERO_FRONT])
    return max(front, 0.0), max(rear, 0.0)


@njit(cache=True, nogil=True)
def _resistance_on(p, speed, front, rear):
    """Drag plus rolling resistance with the axle loads already known. [N]"""
    return drag_force(speed, p[P_DRAG_AREA], p[P_AIR_DENSITY]) + p[P_ROLLING] * (front + rear)


@njit(cache=True, nogil=True)
def resistance(p, speed):
    """Drag plus rolling resistance. [N]"""
    front, rear = axle_loads(p, speed)
    return _resistance_on(p, speed, front, rear)


@njit(cache=True, nogil=True)
def _pair_capacity(mu, axle_load, transfer, inv_load_ref, load_sens):
    """:func:`lapsim.vehicle.tire.axle_force_capacity` without divisions (tested equal)."""
    half = 0.5 * axle_load
    if transfer > half:
        transfer = half
    outer = half + transfer
    inner = half - transfer
    base = 1.0 - load_sens
    scale = load_sens * inv_load_ref
    f_outer = base + scale * outer
    f_inner = base + scale * inner
    if f_outer < 0.05:
        f_outer = 0.05
    if f_inner < 0.05:
        f_inner = 0.05
    return mu * (f_outer * outer + f_inner * inner)


@njit(cache=True, nogil=True)
def _tire_mu_long(p, mu, load):
    """Longitudinal friction of a tyre at ``load``: :func:`lapsim.vehicle.tire.friction_coefficient`
    with the longitudinal load sensitivity, without a division (tested equal)."""
    k = p[P_LOAD_SENS_LONG]
    factor = 1.0 - k + k * p[P_INV_LOAD_REF] * load
    return mu * (factor if factor > 0.05 else 0.05)


@njit(cache=True, nogil=True)
def lateral_capacity(p, speed, accel_lat, gfac):
    """Largest lateral tire force at a speed and lateral acceleration (load transfer). [N]

    The sum over both axles of :func:`lapsim.vehicle.tire.axle_force_capacity` with the
    transfer of :func:`lapsim.vehicle.loads.lateral_load_transfer`.
    """
    front, rear = axle_loads(p, speed)
    roll = p[P_MASS] * abs(accel_lat)
    mu = p[P_MU_LAT] * gfac
    inv0 = p[P_INV_LOAD_REF]
    k = p[P_LOAD_SENS]
    return _pair_capacity(mu, front, roll * p[P_ROLL_ARM_FRONT], inv0, k) + _pair_capacity(
        mu, rear, roll * p[P_ROLL_ARM_REAR], inv0, k
    )


@njit(cache=True, nogil=True)
def _cornering_margin(p, speed_sq, curvature_abs, grip_speed, grip_value):
    """Lateral capacity minus the lateral force needed, at speed^2 ``speed_sq``. [N]"""
    speed = math.sqrt(speed_sq)
    accel_lat = speed_sq * curvature_abs
    gfac = grip_factor(speed, grip_speed, grip_value)
    return lateral_capacity(p, speed, accel_lat, gfac) - p[P_MASS] * accel_lat


@njit(cache=True, nogil=True)
def _solve_bound(p, ka, hi, u0, grip_speed, grip_value):
    """Root in u = v^2 of the cornering margin on (0, hi), from the first guess u0."""
    mass = p[P_MASS]
    tol_force = 1e-9 * mass * p[P_GRAVITY]
    lo = 0.0
    if not (0.0 < u0 < hi):
        u0 = 0.5 * hi
    f0 = _cornering_margin(p, u0, ka, grip_speed, grip_value)
    if abs(f0) <= tol_force:
        return u0
    if f0 > 0.0:
        lo = u0
    else:
        hi = u0
    u1 = u0 * (1.0 - 1e-4) if f0 < 0.0 else min(u0 * (1.0 + 1e-4), 0.5 * (u0 + hi))
    f1 = _cornering_margin(p, u1, ka, grip_speed, grip_value)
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
        f1 = _cornering_margin(p, u1, ka, grip_speed, grip_value)
    # converged from either side (to ~1e-11 relative in v^2) or bracketed to that width
    if f1 >= 0.0 or abs(f1) <= tol_force or abs(u1 - u0) <= 1e-11 * u1:
        return u1
    return lo


@njit(cache=True, nogil=True)
def _linear_guess(p, ka, grip_speed, grip_value):
    """Bound in v^2 for constant friction with downforce and no load transfer. [m^2 s^-2]"""
    mass = p[P_MASS]
    mu = p[P_MU_LAT] * grip_factor(0.0, grip_speed, grip_value)
    denom = mass * ka - mu * 0.5 * p[P_AIR_DENSITY] * p[P_LIFT_AREA]
    return mu * mass * p[P_GRAVITY] / denom if denom > 0.0 else -1.0


@njit(cache=True, nogil=True)
def speed_bound_at(p, curvature, grip_speed, grip_value):
    """Highest steady cornering speed on a curvature, capped at the car's top speed. [m s^-1]

    Solves ``lateral_capacity(v, v^2 |kappa|) = m v^2 |kappa|`` for u = v^2 by a safeguarded
    secant method on the bracket [0, cap^2]. The margin is nearly linear in v^2 (downforce and
    the required force both grow with v^2), so a few steps suffice. With no aero and constant
    friction the root is sqrt(mu g / |kappa|).
    """
    cap = p[P_SPEED_CAP]
    ka = abs(curvature)
    if ka < 1e-12:
        return cap
    hi = cap * cap
    if _cornering_margin(p, hi, ka, grip_speed, grip_value) >= 0.0:
        return cap
    guess = _linear_guess(p, ka, grip_speed, grip_value)
    u = _solve_bound(p, ka, hi, guess, grip_speed, grip_value)
    return math.sqrt(u)


@njit(cache=True, nogil=True)
def _capped_curvature(p, grip_speed, grip_value):
    """Largest |kappa| on which the car can still corner at its top speed. [1/m]"""
    hi_u = p[P_SPEED_CAP] * p[P_SPEED_CAP]
    lo = 0.0
    hi = 1.0
    if _cornering_margin(p, hi_u, hi, grip_speed, grip_value) >= 0.0:
        return hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if _cornering_margin(p, hi_u, mid, grip_speed, grip_value) >= 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return lo


@njit(cache=True, nogil=True)
def speed_bound(p, curvature, grip_speed, grip_value):
    """Vehicle-dynamics speed bound at every point of a path. [m s^-1]

    Same result as :func:`speed_bound_at` point by point, faster: the margin at top speed
    falls with |kappa|, so one threshold decides which points are capped, and each solve
    starts from the neighbour's solution scaled by the curvature ratio.
    """
    n = curvature.shape[0]
    out = np.empty(n)
    cap = p[P_SPEED_CAP]
    hi = cap * cap
    # with positive load sensitivity the margin need not fall with |kappa|: check every point
    ka_cap = _capped_curvature(p, grip_speed, grip_value) if p[P_LOAD_SENS] <= 0.0 else 0.0
    prev_u = -1.0
    prev_ka = 0.0
    for i in range(n):
        ka = abs(curvature[i])
        if ka <= ka_cap:
            out[i] = cap
            prev_u = -1.0
            continue
        if prev_u > 0.0:
            guess = prev_u * prev_ka / ka
        else:
            guess = _linear_guess(p, ka, grip_speed, grip_value)
        u = _solve_bound(p, ka, hi, guess, grip_speed, grip_value)
        out[i] = math.sqrt(u)
        prev_u = u
        prev_ka = ka
    return out


@njit(cache=True, nogil=True)
def _ellipse_at(p, speed, curvature, gfac):
    accel_lat = speed * speed * abs(curvature)
    capacity = lateral_capacity(p, speed, accel_lat, gfac)
    return ellipse_factor(p[P_MASS] * accel_lat, capacity)


@njit(cache=True, nogil=True, inline="always")
def _longitudinal_grip(p, speed, curvature, gfac):
    """Axle loads, resistance and the longitudinal friction left by the ellipse per axle.

    Returns ``(front, rear, resistance, mu_front, mu_rear)``. [N], [N], [N], [-], [-]
    """
    e = _ellipse_at(p, speed, curvature, gfac)
    front, rear = axle_loads(p, speed)
    res = _resistance_on(p, speed, front, rear)
    mu_f = e * _tire_mu_long(p, p[P_MU_LONG] * gfac, 0.5 * front)
    mu_r = e * _tire_mu_long(p, p[P_MU_LONG] * gfac, 0.5 * rear)
    return front, rear, res, mu_f, mu_r


@njit(cache=True, nogil=True)
def brake_capacity(p, speed, curvature, gfac):
    """Largest brake force: brakes, front/rear lock-up with load transfer, friction ellipse. [N]"""
    front, rear, res, mu_f, mu_r = _longitudinal_grip(p, speed, curvature, gfac)
    return brake_force_limit(
        p[P_BRAKE_FORCE], p[P_BRAKE_FRONT], mu_f, mu_r, front, rear, res, p[P_H_OVER_L]
    )


@njit(cache=True, nogil=True)
def traction_capacity(p, speed, curvature, gfac):
    """Largest drive force the driven axle can put down (load transfer, ellipse). [N]"""
    front, rear, res, mu_f, mu_r = _longitudinal_grip(p, speed, curvature, gfac)
    return traction_limit(int(p[P_DRIVEN]), mu_f, mu_r, front, rear, res, p[P_H_OVER_L])


@njit(cache=True, nogil=True)
def backward_pass(p, curvature, seg, bound, closed, grip_speed, grip_value):
    """Fastest speed at each point from which every later bound can still be met. [m s^-1]"""
    n = bound.shape[0]
    out = bound.copy()
    mass = p[P_MASS]
    if closed:
        start = int(np.argmin(bound))
        steps = n - 1
    else:
        start = n - 1
        steps = n - 1
    j = start
    for _ in range(steps):
        i = j - 1 if j > 0 else n - 1
        v = out[j]
        gfac = grip_factor(v, grip_speed, grip_value)
        # segment i is driven on the curvature of point i, as in the forward pass
        decel = (brake_capacity(p, v, curvature[i], gfac) + resistance(p, v)) / mass
        reach = math.sqrt(v * v + 2.0 * decel * seg[i])
        if reach < out[i]:
            out[i] = reach
        j = i
    return out


@njit(cache=True, nogil=True)
def _gear_force(p, speed, ratio, first, curve_speed, curve_torque):
    """Full-load drive force in one gear; 0 at or above the rev limit or below idle."""
    w = engine_speed_from_road_speed(speed, ratio, p[P_WHEEL_RADIUS])
    if w >= p[P_REV_LIMIT] * (1.0 - 1e-9):
        return 0.0
    if first:
        w = max(w, p[P_LAUNCH])
    elif w < p[P_IDLE]:
        return 0.0
    torque = engine_torque(w, curve_speed, curve_torque)
    return wheel_force(torque, ratio, p[P_EFFICIENCY], p[P_WHEEL_RADIUS])


@njit(cache=True, nogil=True)
def best_gear(p, speed, ratios, curve_speed, curve_torque):
    """Index of the gear with the most drive force at a speed (within idle and rev limit)."""
    best = -1
    best_force = -1.0
    for g in range(ratios.shape[0]):
        w = engine_speed_from_road_speed(speed, ratios[g], p[P_WHEEL_RADIUS])
        if w >= p[P_REV_LIMIT] * (1.0 - 1e-9):
            continue
        if g > 0 and w < p[P_IDLE]:
            continue
        force = _gear_force(p, speed, ratios[g], g == 0, curve_speed, curve_torque)
        if force > best_force:
            best_force = force
            best = g
    if best < 0:
        # over the rev limit in every gear (top gear) or below idle in every gear (first)
        w_top = engine_speed_from_road_speed(speed, ratios[ratios.shape[0] - 1], p[P_WHEEL_RADIUS])
        best = ratios.shape[0] - 1 if w_top >= p[P_IDLE] else 0
    return best


@njit(cache=True, nogil=True)
def _braking_ahead(back, seg, start, speed, distance, closed):
    """Whether the car must slow below ``speed`` (or an open course ends) within ``distance``."""
    n = back.shape[0]
    k = start
    covered = 0.0
    while covered < distance:
        if back[k] < speed * (1.0 - 1e-9):
            return True
        if k == n - 1 and not closed:
            return True
        covered += seg[k]
        k = k + 1 if k + 1 < n else 0
    return False


@njit(cache=True, nogil=True, inline="always")
def drive_step(p, v, t_del, dt_prev, kappa, ds, v_back_next, ratio, first, shifting,
               curve_speed, curve_torque, grip_speed, grip_value):
    """One step of the forward pass, once the gear for it is chosen.

    Parameters are the state at the start of the segment: speed ``v`` [m/s], delivered engine
    torque ``t_del`` [N m], the previous step's time ``dt_prev`` [s] (first estimate for the
    throttle lag), the segment's curvature [1/m] and length [m], the backward profile at its
    end [m/s], the overall ratio of the gear, whether it is first gear (clutch slip at launch)
    and whether a shift is in progress (no drive torque).

    Returns ``(v_next, t_del_next, dt, limit, throttle, brake, t_used, engine_speed)``. The
    racing-line gradient (:mod:`lapsim.optimize.gates_gradient`) differentiates this function.
    """
    mass = p[P_MASS]
    radius = p[P_WHEEL_RADIUS]
    eff = p[P_EFFICIENCY]
    rev = p[P_REV_LIMIT]
    tau = p[P_THROTTLE_TAU]
    force_tol = 1e-9 * mass * p[P_GRAVITY]  # below this a force is rounding noise [N]
    gfac = grip_factor(v, grip_speed, grip_value)
    w = engine_speed_from_road_speed(v, ratio, radius)
    if first:
        w = max(w, p[P_LAUNCH])
    # at the rev limiter the engine can hold the limit (the speed is capped below)
    t_full = engine_torque(min(w, rev), curve_speed, curve_torque)
    # --- what the car can reach -------------------------------------------------------------
    f_traction = traction_capacity(p, v, kappa, gfac)
    res = resistance(p, v)
    lagging = (not shifting) and tau > 0.0 and t_del < t_full
    dt_est = dt_prev
    v_next = 0.0
    f_engine = 0.0
    for _it in range(2 if lagging else 1):
        if shifting:
            t_avail = 0.0
        elif lagging:
            t_avail = t_del + (t_full - t_del) * (1.0 - math.exp(-dt_est / tau))
        else:
            t_avail = t_full
        f_engine = wheel_force(t_avail, ratio, eff, radius)
        f_drive = min(f_engine, f_traction)
        v2 = v * v + 2.0 * ds * (f_drive - res) / mass
        v_next = math.sqrt(v2) if v2 > 0.0 else 0.0
        if v + v_next > 1e-9:
            dt_est = 2.0 * ds / (v + v_next)
    if shifting:
        limit = LIMIT_SHIFT
    elif f_traction < f_engine:
        limit = LIMIT_TRACTION
    else:
        limit = LIMIT_POWER
    v_cap = v_back_next
    rev_binds = False
    if not shifting:
        v_rev = rev * radius / ratio
        if v_rev <= v_cap:
            v_cap = v_rev
            rev_binds = True
    if v_next >= v_cap:
        v_next = v_cap
        f_req = mass * (v_next * v_next - v * v) / (2.0 * ds) + res
        if rev_binds:
            limit = LIMIT_REV
        else:
            limit = LIMIT_BRAKING if f_req < -force_tol else LIMIT_CORNERING
    else:
        f_req = mass * (v_next * v_next - v * v) / (2.0 * ds) + res
    # --- pedals and delivered torque --------------------------------------------------------
    throttle = 0.0
    brake = 0.0
    t_used = 0.0
    if f_req < -force_tol:
        brake = min(-f_req / p[P_BRAKE_FORCE], 1.0)
        if not shifting:
            t_del = 0.0
    elif not shifting:
        # driving (or coasting, f_req ~ 0); during a shift the torque before it is kept,
        # so that it comes back as it was once the new gear is in
        t_used = max(f_req, 0.0) * radius / (ratio * eff)
        if limit == LIMIT_POWER:
            throttle = 1.0  # pedal floored; the delivered torque may still be building up
        elif t_full > 0.0:
            throttle = min(max(t_used / t_full, 0.0), 1.0)
        t_del = t_used
    dt = 2.0 * ds / (v + v_next) if v + v_next > 1e-9 else 0.0
    return v_next, t_del, dt, limit, throttle, brake, t_used, w


@njit(cache=True, nogil=True)
def _forward_lap(
    p, curvature, seg, back, closed, ratios, curve_speed, curve_torque, grip_speed, grip_value,
    start, state, speed, gear_out, engine_out, throttle_out, brake_out, limit_out,
    shift_dir_out, shift_elapsed_out, torque_out, dt_out, record, compare,
):
    """One pass of the forward integration; ``state`` is updated in place.

    state = [speed, gear, delivered torque, shift remaining, shift direction, shift elapsed,
    time since the last shift, direction of the last shift, previous dt, status]

    ``record[i]`` keeps the state at the start of step i. With ``compare`` (a repeat pass of a
    flying lap) the pass stops as soon as its state equals the previous pass's state at the
    same point: from there on that pass's results stand. Returns True when it stopped so.
    """
    n = back.shape[0]
    radius = p[P_WHEEL_RADIUS]
    rev = p[P_REV_LIMIT]
    hold = p[P_GEAR_HOLD]
    hyst = p[P_GEAR_HYSTERESIS]
    n_gears = ratios.shape[0]
    v = state[0]
    gear = int(state[1])
    t_del = state[2]
    shift_rem = state[3]
    shift_dir = int(state[4])
    shift_elapsed = state[5]
    since_shift = state[6]
    last_dir = int(state[7])
    dt_prev = state[8]
    status = STATUS_OK
    steps = n if closed else n - 1
    i = start
    for _ in range(steps):
        j = i + 1 if i + 1 < n else 0
        rec = record[i]
        since_clipped = min(since_shift, hold)
        if compare and (
            abs(rec[0] - v) <= 1e-12 * max(v, 1.0) and int(rec[1]) == gear
            and abs(rec[2] - t_del) <= 1e-9 * max(abs(t_del), 1.0)
            and abs(max(rec[3], 0.0) - max(shift_rem, 0.0)) <= 1e-12
            and int(rec[4]) == shift_dir and abs(rec[5] - since_clipped) <= 1e-12
            and int(rec[6]) == last_dir and abs(rec[7] - dt_prev) <= 1e-12 * dt_prev
        ):
            return True
        rec[0] = v
        rec[1] = gear
        rec[2] = t_del
        rec[3] = shift_rem
        rec[4] = shift_dir
        rec[5] = since_clipped
        rec[6] = last_dir
        rec[7] = dt_prev
        ds = seg[i]
        kappa = curvature[i]
        # --- gear choice: most drive force, one gear at a time, no quick reversal -----------
        if shift_rem <= 0.0:
            shift_dir = 0
            w_cur = engine_speed_from_road_speed(v, ratios[gear], radius)
            f_cur = _gear_force(p, v, ratios[gear], gear == 0, curve_speed, curve_torque)
            target = gear
            f_best = f_cur * (1.0 + hyst)
            forced = False
            up_ok = last_dir >= 0 or since_shift >= hold
            down_ok = last_dir <= 0 or since_shift >= hold
            if gear + 1 < n_gears and up_ok:
                if w_cur >= rev * (1.0 - 1e-6):
                    target = gear + 1  # on the limiter: up, unless that reverses a fresh shift
                    forced = True
                else:
                    f_up = _gear_force(p, v, ratios[gear + 1], False, curve_speed, curve_torque)
                    if f_up > f_best:
                        target = gear + 1
                        f_best = f_up
                # an up-shift pays only if the car keeps accelerating for a while after it
                if target > gear and _braking_ahead(
                    back, seg, j, v, UPSHIFT_LOOKAHEAD * v * p[P_SHIFT_TIME], closed
                ):
                    target = gear
                    forced = False
                    f_best = f_cur * (1.0 + hyst)
            if gear > 0 and not forced and down_ok:
                w_down = engine_speed_from_road_speed(v, ratios[gear - 1], radius)
                if w_cur < p[P_IDLE]:
                    target = gear - 1
                elif w_down < DOWNSHIFT_REV_SHARE * rev:
                    f_down = _gear_force(
                        p, v, ratios[gear - 1], gear - 1 == 0, curve_speed, curve_torque
                    )
                    if f_down > f_best:
                        target = gear - 1
            if target != gear:
                shift_dir = 1 if target > gear else -1
                gear = target
                shift_rem = p[P_SHIFT_TIME]
                shift_elapsed = 0.0
                last_dir = shift_dir
                since_shift = 0.0
        shifting = shift_rem > 0.0
        (v_next, t_del, dt, limit, throttle, brake, t_used, w) = drive_step(
            p, v, t_del, dt_prev, kappa, ds, back[j], ratios[gear], gear == 0, shifting,
            curve_speed, curve_torque, grip_speed, grip_value,
        )
        if v + v_next <= 1e-9:
            status = STATUS_STALLED
        speed[i] = v
        gear_out[i] = gear
        engine_out[i] = w
        throttle_out[i] = throttle
        brake_out[i] = brake
        limit_out[i] = limit
        shift_dir_out[i] = shift_dir if shifting else 0
        shift_elapsed_out[i] = shift_elapsed if shifting else 0.0
        torque_out[i] = t_used
        dt_out[i] = dt
        if status != STATUS_OK:
            break
        if shifting:
            shift_rem -= dt
            shift_elapsed += dt
        since_shift += dt
        dt_prev = dt if dt > 0.0 else dt_prev
        v = v_next
        i = j
    state[0] = v
    state[1] = gear
    state[2] = t_del
    state[3] = shift_rem
    state[4] = shift_dir
    state[5] = shift_elapsed
    state[6] = since_shift
    state[7] = last_dir
    state[8] = dt_prev
    state[9] = status
    return False


@njit(cache=True, nogil=True)
def time_and_accel(speed, dt, seg, closed):
    """Time at each point (from dt per segment) and the longitudinal acceleration per segment.

    Returns ``(time, accel_long)``; for an open path the last point repeats the last segment's
    acceleration. [s], [m s^-2]
    """
    n = speed.shape[0]
    time = np.empty(n)
    accel = np.empty(n)
    t = 0.0
    for i in range(n):
        time[i] = t
        t += dt[i]
        if i + 1 < n:
            accel[i] = (speed[i + 1] ** 2 - speed[i] ** 2) / (2.0 * seg[i])
        elif closed:
            accel[i] = (speed[0] ** 2 - speed[i] ** 2) / (2.0 * seg[i])
        else:
            accel[i] = accel[i - 1] if n > 1 else 0.0
    return time, accel


@njit(cache=True, nogil=True)
def _same_state(a, b, hold):
    """Whether two powertrain states at the start line lead to the same lap."""
    if abs(a[0] - b[0]) > 1e-9 * max(a[0], 1.0):  # speed
        return False
    if int(a[1]) != int(b[1]) or int(a[4]) != int(b[4]) or int(a[7]) != int(b[7]):
        return False  # gear, shift direction, direction of the last shift
    if abs(a[2] - b[2]) > 1e-6 * max(abs(a[2]), 1.0):  # delivered torque
        return False
    if abs(max(a[3], 0.0) - max(b[3], 0.0)) > 1e-9:  # shift time remaining
        return False
    # the time since the last shift matters only until the hold time has passed
    return abs(min(a[6], hold) - min(b[6], hold)) <= 1e-9


@njit(cache=True, nogil=True)
def simulate(p, curvature, seg, closed, ratios, curve_speed, curve_torque, grip_speed, grip_value):
    """Run the whole lap simulation; see the module docstring.

    Returns ``(bound, back, speed, gear, engine_speed, throttle, brake, limit, shift_dir,
    shift_elapsed, torque, dt, status, passes)``, every array of the path's length; ``dt[i]`` is
    the time to drive segment i (for an open path the last entry is 0).
    """
    n = curvature.shape[0]
    bound = speed_bound(p, curvature, grip_speed, grip_value)
    back = backward_pass(p, curvature, seg, bound, closed, grip_speed, grip_value)
    speed = np.empty(n)
    gear = np.zeros(n, dtype=np.int64)
    engine = np.empty(n)
    throttle = np.zeros(n)
    brake = np.zeros(n)
    limit = np.zeros(n, dtype=np.int64)
    shift_dir = np.zeros(n, dtype=np.int64)
    shift_elapsed = np.zeros(n)
    torque = np.zeros(n)
    dt = np.zeros(n)
    state = np.zeros(10)
    state[6] = 1e9  # no shift yet
    if closed:
        start = int(np.argmin(back))
        v0 = back[start]
    else:
        start = 0
        v0 = 0.0
    g0 = best_gear(p, v0, ratios, curve_speed, curve_torque)
    state[0] = v0
    state[1] = g0
    w0 = engine_speed_from_road_speed(v0, ratios[g0], p[P_WHEEL_RADIUS])
    if g0 == 0:
        w0 = max(w0, p[P_LAUNCH])
    state[2] = engine_torque(w0, curve_speed, curve_torque)
    state[8] = 0.1
    passes = 0
    record = np.zeros((n, 8))
    previous = state.copy()
    for _ in range(MAX_FLYING_PASSES):
        passes += 1
        synced = _forward_lap(
            p, curvature, seg, back, closed, ratios, curve_speed, curve_torque, grip_speed,
            grip_value, start, state, speed, gear, engine, throttle, brake, limit, shift_dir,
            shift_elapsed, torque, dt, record, passes > 1,
        )
        if not closed or state[9] != STATUS_OK:
            break
        # flying lap: repeat from the end state until the whole powertrain state repeats
        # (or the repeat pass runs into the previous pass's trajectory)
        if synced or _same_state(previous, state, p[P_GEAR_HOLD]):
            break
        if passes == MAX_FLYING_PASSES:
            state[9] = STATUS_NOT_PERIODIC
            break
        previous[:] = state
    if not closed:
        speed[n - 1] = state[0]
        gear[n - 1] = gear[n - 2]
        engine[n - 1] = engine_speed_from_road_speed(
            state[0], ratios[gear[n - 1]], p[P_WHEEL_RADIUS]
        )
        throttle[n - 1] = throttle[n - 2]
        brake[n - 1] = brake[n - 2]
        limit[n - 1] = limit[n - 2]
        torque[n - 1] = torque[n - 2]
    return (
        bound, back, speed, gear, engine, throttle, brake, limit, shift_dir, shift_elapsed,
        torque, dt, int(state[9]), passes,
    )
