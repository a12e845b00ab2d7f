"""The driving pass of the lap simulation: stepped in time with the powertrain state.

Gear (most drive force, one gear at a time, no quick reversal), shifts in progress (no drive
torque, lasting exactly the shift time), engine speed, throttle and the delivered torque
with a first-order lag on its build-up, the rev limit, and traction from
:func:`lapsim.simulate.limits.traction_capacity`. The speed is the smaller of what the car
can reach and the braking pass's profile, so it never exceeds the speed bound. Compiled
``nogil`` with numba.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.limits import (
    brake_capacity,
    cornering_resistance,
    speed_grip,
    traction_allows,
    traction_capacity,
)
from lapsim.vehicle.powertrain import (
    REV_LIMIT_TOL,
    engine_speed_from_road_speed,
    engine_torque,
    gear_force,
    wheel_force,
)
from lapsim.vehicle.response import lags, torque_build_up

#: Shortest time between two shifts in opposite directions (stops gear hunting). [s]
GEAR_HOLD_TIME = 1.0
#: A non-forced shift needs this much more drive force in the new gear. [-]
GEAR_HYSTERESIS = 0.02
#: A down-shift must leave the engine at most this share of the rev limit, so that a short
#: lift does not end in an up-shift at the limiter moments later. [-]
DOWNSHIFT_REV_SHARE = 0.95
#: No up-shift when the car must brake within this many shift distances (v * shift time):
#: the shift would cost its time without drive and gain nothing after it. [-]
UPSHIFT_LOOKAHEAD = 2.0

# What limits the car at a point (names in lapsim.simulate.result.LIMIT_NAMES).
LIMIT_CORNERING = 0
LIMIT_TRACTION = 1
LIMIT_POWER = 2
LIMIT_REV = 3
LIMIT_BRAKING = 4
LIMIT_SHIFT = 5
LIMIT_DRIVER = 6  # the driver's pedal rates or pedal change (lapsim.simulate.driver)

STATUS_OK = 0
STATUS_STALLED = 1
STATUS_NOT_PERIODIC = 2


class DriveState(NamedTuple):
    """The powertrain state at the start of a step."""

    speed: float  # [m s^-1]
    gear: int  # 0 = first
    torque: float  # delivered engine torque [N m]
    shift_remaining: float  # time left of the shift in progress [s]
    shift_dir: int  # +1 up, -1 down, 0 none
    shift_elapsed: float  # time since the shift in progress began [s]
    since_shift: float  # time since the last shift began [s]
    last_dir: int  # direction of the last shift
    dt_prev: float  # previous step's time (first estimate for the throttle lag) [s]


class Step(NamedTuple):
    """What one step of the driving pass gives."""

    speed: float  # at the end of the segment [m s^-1]
    torque: float  # delivered engine torque after it [N m]
    dt: float  # time to drive the segment [s]
    limit: int  # LIMIT_* code
    throttle: float  # [-]
    brake: float  # [-]
    torque_used: float  # engine torque the step needs [N m]
    engine_speed: float  # [rad s^-1]


class Trace(NamedTuple):
    """Per-point outputs of the driving pass, every array of the path's length."""

    speed: np.ndarray
    gear: np.ndarray
    engine_speed: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray
    limit: np.ndarray
    shift_dir: np.ndarray
    shift_elapsed: np.ndarray
    torque: np.ndarray
    dt: np.ndarray


@njit(cache=True, nogil=True)
def new_trace(n):
    """A :class:`Trace` of ``n`` points, zeros."""
    return Trace(
        np.zeros(n),
        np.zeros(n, dtype=np.int64),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int64),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
    )


@njit(cache=True, nogil=True)
def best_gear(p, t, speed):
    """Index of the gear with the most drive force at a speed (within idle and rev limit)."""
    best = -1
    best_force = -1.0
    n_gears = t.ratios.shape[0]
    for g in range(n_gears):
        w = engine_speed_from_road_speed(speed, t.ratios[g], p.wheel_radius)
        if w >= p.rev_limit * (1.0 - REV_LIMIT_TOL):
            continue
        if g > 0 and w < p.idle:
            continue
        force = gear_force(p, t, speed, g)
        if force > best_force:
            best_force = force
            best = g
    if best < 0:
        # over the rev limit in every gear (top gear) or below idle in every gear (first)
        w_top = engine_speed_from_road_speed(speed, t.ratios[n_gears - 1], p.wheel_radius)
        best = n_gears - 1 if w_top >= p.idle else 0
    return best


@njit(cache=True, nogil=True)
def start_state(p, t, speed):
    """The state of a car at ``speed`` in its best gear with the full-load torque delivered."""
    gear = best_gear(p, t, speed)
    w = engine_speed_from_road_speed(speed, t.ratios[gear], p.wheel_radius)
    if gear == 0:
        w = max(w, p.launch)
    torque = engine_torque(w, t.curve_speed, t.curve_torque)
    return DriveState(speed, gear, torque, 0.0, 0, 0.0, 1e9, 0, 0.1)


@njit(cache=True, nogil=True)
def start_state_in(p, t, speed, gear):
    """The state of a car at ``speed`` in ``gear`` with the full-load torque delivered."""
    w = engine_speed_from_road_speed(speed, t.ratios[gear], p.wheel_radius)
    if gear == 0:
        w = max(w, p.launch)
    torque = engine_torque(min(w, p.rev_limit), t.curve_speed, t.curve_torque)
    return DriveState(speed, gear, torque, 0.0, 0, 0.0, 1e9, 0, 0.1)


@njit(cache=True, nogil=True)
def braking_ahead(back, seg, start, speed, distance, closed):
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
def drive_step(
    p, t, v, t_del, dt_prev, kappa, ds, v_back_next, gear, shift_left, throttle_cap, brake_min
):
    """One step of the driving pass, once the gear for it is chosen.

    Parameters are the state at the start of the segment: speed ``v`` [m/s], delivered engine
    torque ``t_del`` [N m], the previous step's time ``dt_prev`` [s] (first estimate for the
    throttle lag), the segment's curvature [1/m] and length [m], the braking profile at its
    end [m/s], the gear (0 = first: clutch slip at launch) and the time a shift in progress
    still takes, ``shift_left`` [s] (0: none). While it runs there is no drive torque; the
    step in which it ends coasts for that time and drives in the new gear for the rest, so
    that a shift lasts its time whatever the spacing of the points. A human driver's pedals
    (:mod:`lapsim.simulate.driver`): the throttle at most ``throttle_cap`` (1: floored if need
    be) and the brake at least ``brake_min`` (0: none), shares of full travel. Returns a
    :class:`Step`. The racing-line gradient
    (:mod:`lapsim.simulate.adjoint`) differentiates this function.
    """
    mass = p.mass
    radius = p.wheel_radius
    ratio = t.ratios[gear]
    rev = p.rev_limit
    force_tol = 1e-9 * mass * p.gravity  # below this a force is rounding noise [N]
    gfac = speed_grip(t, v)
    w = engine_speed_from_road_speed(v, ratio, radius)
    if gear == 0:
        w = max(w, p.launch)
    # at the rev limiter the engine can hold the limit (the speed is capped below)
    t_full = engine_torque(min(w, rev), t.curve_speed, t.curve_torque)
    t_target = t_full if throttle_cap >= 1.0 else t_full * max(throttle_cap, 0.0)
    # --- what the car can reach -------------------------------------------------------------
    res = cornering_resistance(p, t, v, kappa, gfac)
    # the share of the segment without drive torque (a shift in progress), from the time a
    # coast over the whole segment takes
    coast = 0.0
    if shift_left > 0.0:
        v2 = v * v - 2.0 * ds * res / mass
        v_coast = math.sqrt(v2) if v2 > 0.0 else 0.0
        dt_coast = 2.0 * ds / (v + v_coast) if v + v_coast > 1e-9 else math.inf
        coast = 1.0 if dt_coast <= shift_left else shift_left / dt_coast
    shifting = coast >= 1.0
    drive = 1.0 - coast
    # the traction limit is solved for only when the engine's force might exceed it (most
    # steps are power-limited, and a check is one evaluation where the solve is several)
    f_traction = -1.0
    lagging = (not shifting) and t_del < t_target and lags(p)
    dt_est = dt_prev
    v_next = 0.0
    f_engine = 0.0
    t_avail = 0.0
    for _it in range(2 if lagging else 1):
        if shifting:
            t_avail = 0.0
        elif lagging:
            t_avail = t_del + (t_target - t_del) * torque_build_up(p, dt_est * drive, w)
        else:
            t_avail = t_target
        f_engine = wheel_force(t_avail, ratio, p.efficiency, radius)
        if f_traction < 0.0 and not traction_allows(p, v, kappa, gfac, res, f_engine):
            f_traction = traction_capacity(p, v, kappa, gfac, res)
        f_drive = f_engine if f_traction < 0.0 else min(f_engine, f_traction)
        v2 = v * v + 2.0 * ds * (drive * f_drive - res) / mass
        v_next = math.sqrt(v2) if v2 > 0.0 else 0.0
        if v + v_next > 1e-9:
            dt_est = 2.0 * ds / (v + v_next)
    if coast > 0.0:
        limit = LIMIT_SHIFT
    elif 0.0 <= f_traction < f_engine:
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
    held = False
    if brake_min > 0.0 and f_req > -brake_min * p.brake_force:
        # the driver's foot is still on the brake (or already on it): at least brake_min,
        # as much as the tyres allow
        f_brake = min(brake_min * p.brake_force, brake_capacity(p, v, kappa, gfac, res))
        v2 = v * v - 2.0 * ds * (f_brake + res) / mass
        v_held = math.sqrt(v2) if v2 > 0.0 else 0.0
        # (at the tyres' limit the pedal may ask more than the step already brakes)
        held = True
        if v_held < v_next:
            v_next = v_held
            f_req = -f_brake
            limit = LIMIT_DRIVER
    elif throttle_cap < 1.0 and limit == LIMIT_POWER:
        limit = LIMIT_DRIVER
    # --- pedals and delivered torque --------------------------------------------------------
    throttle = 0.0
    brake = 0.0
    t_used = 0.0
    if f_req < -force_tol or held:
        # the pedal; where the driver holds it on, the force is what the tyres allow
        brake = min(max(brake_min, -f_req / p.brake_force), 1.0)
        if not shifting:
            t_del = 0.0
    elif not shifting:
        # driving (or coasting, f_req ~ 0); during a shift the torque before it is kept,
        # so that it comes back as it was once the new gear is in
        # (the torque of the part of the segment driven in gear)
        t_used = max(f_req, 0.0) * radius / (ratio * p.efficiency * drive)
        if limit in (LIMIT_POWER, LIMIT_REV, LIMIT_DRIVER, LIMIT_SHIFT):
            # pedal floored, or as far as the driver has pressed it yet; the delivered
            # torque may still be building up, the rev limiter cuts it, or the shift that
            # ends in this step leaves only part of it to drive
            throttle = min(max(throttle_cap, 0.0), 1.0)
        elif t_full > 0.0:
            throttle = min(max(t_used / t_full, 0.0), 1.0)
        # the limiter cuts the torque the engine gives, not the throttle or the boost built
        # up behind it: that torque is back as soon as the next gear is in
        t_del = max(t_used, t_avail) if limit == LIMIT_REV else t_used
    dt = 2.0 * ds / (v + v_next) if v + v_next > 1e-9 else 0.0
    return Step(v_next, t_del, dt, limit, throttle, brake, t_used, w)


@njit(cache=True, nogil=True)
def _holds_gear(p, t, speed, gear, force):
    """Whether a car at ``speed`` down-shifted into ``gear`` could stay in it until the shift
    back up is allowed (:data:`GEAR_HOLD_TIME`): at full drive ``force`` [N] with no
    resistance, the quickest it can, it must not reach the rev limit sooner. (Otherwise it
    would wait on the limiter, the torque of the next gear out of reach.)"""
    v_rev = p.rev_limit * p.wheel_radius / t.ratios[gear]
    return (v_rev - speed) * p.mass >= force * (GEAR_HOLD_TIME + p.shift_time)


@njit(cache=True, nogil=True)
def choose_gear(p, t, s, back, seg, j, closed):
    """The gear for the next step and the shift it starts, if any: returns a new state."""
    gear = s.gear
    w_cur = engine_speed_from_road_speed(s.speed, t.ratios[gear], p.wheel_radius)
    f_cur = gear_force(p, t, s.speed, gear)
    target = gear
    f_best = f_cur * (1.0 + GEAR_HYSTERESIS)
    forced = False
    up_ok = s.last_dir >= 0 or s.since_shift >= GEAR_HOLD_TIME
    down_ok = s.last_dir <= 0 or s.since_shift >= GEAR_HOLD_TIME
    n_gears = t.ratios.shape[0]
    if gear + 1 < n_gears and up_ok:
        if w_cur >= p.rev_limit * (1.0 - 1e-6):
            target = gear + 1  # on the limiter: up, unless that reverses a fresh shift
            forced = True
        else:
            f_up = gear_force(p, t, s.speed, gear + 1)
            if f_up > f_best:
                target = gear + 1
                f_best = f_up
        # an up-shift pays only if the car keeps accelerating for a while after it
        if target > gear and braking_ahead(
            back, seg, j, s.speed, UPSHIFT_LOOKAHEAD * s.speed * p.shift_time, closed
        ):
            target = gear
            forced = False
            f_best = f_cur * (1.0 + GEAR_HYSTERESIS)
    if gear > 0 and not forced and down_ok:
        w_down = engine_speed_from_road_speed(s.speed, t.ratios[gear - 1], p.wheel_radius)
        below_idle = w_cur < p.idle
        if below_idle:
            target = gear - 1
        elif w_down < DOWNSHIFT_REV_SHARE * p.rev_limit:
            f_down = gear_force(p, t, s.speed, gear - 1)
            if f_down > f_best and _holds_gear(p, t, s.speed, gear - 1, f_down):
                target = gear - 1
    if target == gear:
        return DriveState(
            s.speed,
            gear,
            s.torque,
            s.shift_remaining,
            0,
            s.shift_elapsed,
            s.since_shift,
            s.last_dir,
            s.dt_prev,
        )
    direction = 1 if target > gear else -1
    return DriveState(
        s.speed, target, s.torque, p.shift_time, direction, 0.0, 0.0, direction, s.dt_prev
    )


@njit(cache=True, nogil=True)
def follow_schedule(p, s, target):
    """The state for the next step when the gear schedule asks for gear ``target`` (0 =
    first): unchanged, or a shift towards it begun (one gear at a time)."""
    if target == s.gear or target < 0:
        return DriveState(
            s.speed,
            s.gear,
            s.torque,
            s.shift_remaining,
            0,
            s.shift_elapsed,
            s.since_shift,
            s.last_dir,
            s.dt_prev,
        )
    direction = 1 if target > s.gear else -1
    return DriveState(
        s.speed,
        s.gear + direction,
        s.torque,
        p.shift_time,
        direction,
        0.0,
        0.0,
        direction,
        s.dt_prev,
    )


@njit(cache=True, nogil=True)
def advance(s, st, shifting):
    """The powertrain state after the step ``st`` from ``s`` (a shift in progress counts
    down)."""
    return DriveState(
        st.speed,
        s.gear,
        st.torque,
        s.shift_remaining - st.dt if shifting else s.shift_remaining,
        s.shift_dir,
        s.shift_elapsed + st.dt if shifting else s.shift_elapsed,
        s.since_shift + st.dt,
        s.last_dir,
        st.dt if st.dt > 0.0 else s.dt_prev,
    )


@njit(cache=True, nogil=True)
def record_step(trace, i, s, st, shifting):
    """Write the step ``st`` from state ``s`` at point ``i`` into ``trace``."""
    trace.speed[i] = s.speed
    trace.gear[i] = s.gear
    trace.engine_speed[i] = st.engine_speed
    trace.throttle[i] = st.throttle
    trace.brake[i] = st.brake
    trace.limit[i] = st.limit
    trace.shift_dir[i] = s.shift_dir if shifting else 0
    trace.shift_elapsed[i] = s.shift_elapsed if shifting else 0.0
    trace.torque[i] = st.torque_used
    trace.dt[i] = st.dt


@njit(cache=True, nogil=True)
def first_state(p, t, back, closed, schedule):
    """Where a pass starts and the state there: a closed lap at its slowest point of the
    braking profile in the gear the schedule (if any) asks, an open one from standstill.
    Returns ``(start, state)``."""
    if not closed:
        return 0, start_state(p, t, 0.0)
    start = int(np.argmin(back))
    state = start_state(p, t, back[start])
    if schedule.shape[0] > 0 and schedule[start] != state.gear:
        state = start_state_in(p, t, back[start], schedule[start])
    return start, state


@njit(cache=True, nogil=True)
def finish_open(p, t, trace, state):
    """The last point of an open course's trace: its speed, the rest as the last step's."""
    last = trace.speed.shape[0] - 1
    trace.speed[last] = state.speed
    trace.gear[last] = trace.gear[last - 1]
    trace.engine_speed[last] = engine_speed_from_road_speed(
        state.speed, t.ratios[trace.gear[last]], p.wheel_radius
    )
    trace.throttle[last] = trace.throttle[last - 1]
    trace.brake[last] = trace.brake[last - 1]
    trace.limit[last] = trace.limit[last - 1]
    trace.torque[last] = trace.torque[last - 1]


# columns of the per-point record of a pass (see forward_lap)
_R_SPEED, _R_GEAR, _R_TORQUE, _R_SHIFT_REM, _R_SHIFT_DIR, _R_SINCE, _R_LAST_DIR, _R_DT = range(8)
RECORD_WIDTH = 8


@njit(cache=True, nogil=True)
def _same_as_record(rec, s, since_clipped):
    return (
        abs(rec[_R_SPEED] - s.speed) <= 1e-12 * max(s.speed, 1.0)
        and int(rec[_R_GEAR]) == s.gear
        and abs(rec[_R_TORQUE] - s.torque) <= 1e-9 * max(abs(s.torque), 1.0)
        and abs(max(rec[_R_SHIFT_REM], 0.0) - max(s.shift_remaining, 0.0)) <= 1e-12
        and int(rec[_R_SHIFT_DIR]) == s.shift_dir
        and abs(rec[_R_SINCE] - since_clipped) <= 1e-12
        and int(rec[_R_LAST_DIR]) == s.last_dir
        and abs(rec[_R_DT] - s.dt_prev) <= 1e-12 * s.dt_prev
    )


@njit(cache=True, nogil=True)
def forward_lap(p, t, curvature, seg, back, closed, start, s, trace, record, compare, schedule):
    """One driving pass from point ``start`` in state ``s``; fills ``trace``.

    ``schedule`` is the gear to be in at each point (0 = first; a shift towards it begins
    where it differs from the gear engaged); an empty array lets :func:`choose_gear` pick the
    gears as it goes.

    ``record`` (n x :data:`RECORD_WIDTH`) keeps the state at the start of each step. With
    ``compare`` (a repeat pass of a flying lap) the pass stops as soon as its state equals the
    previous pass's at the same point: from there on that pass's results stand.

    Returns ``(state at the end, status, synced)``.
    """
    n = back.shape[0]
    status = STATUS_OK
    steps = n if closed else n - 1
    i = start
    for _ in range(steps):
        j = i + 1 if i + 1 < n else 0
        rec = record[i]
        since_clipped = min(s.since_shift, GEAR_HOLD_TIME)
        if compare and _same_as_record(rec, s, since_clipped):
            return s, status, True
        rec[_R_SPEED] = s.speed
        rec[_R_GEAR] = s.gear
        rec[_R_TORQUE] = s.torque
        rec[_R_SHIFT_REM] = s.shift_remaining
        rec[_R_SHIFT_DIR] = s.shift_dir
        rec[_R_SINCE] = since_clipped
        rec[_R_LAST_DIR] = s.last_dir
        rec[_R_DT] = s.dt_prev
        if s.shift_remaining <= 0.0:
            if schedule.shape[0] > 0:
                s = follow_schedule(p, s, schedule[i])
            else:
                s = choose_gear(p, t, s, back, seg, j, closed)
        shifting = s.shift_remaining > 0.0
        st = drive_step(
            p,
            t,
            s.speed,
            s.torque,
            s.dt_prev,
            curvature[i],
            seg[i],
            back[j],
            s.gear,
            s.shift_remaining if shifting else 0.0,
            1.0,
            0.0,
        )
        if s.speed + st.speed <= 1e-9:
            status = STATUS_STALLED
        record_step(trace, i, s, st, shifting)
        if status != STATUS_OK:
            break
        s = advance(s, st, shifting)
        i = j
    return s, status, False


@njit(cache=True, nogil=True)
def same_state(a, b):
    """Whether two powertrain states at the start line lead to the same lap."""
    if abs(a.speed - b.speed) > 1e-9 * max(a.speed, 1.0):
        return False
    if a.gear != b.gear or a.shift_dir != b.shift_dir or a.last_dir != b.last_dir:
        return False
    if abs(a.torque - b.torque) > 1e-6 * max(abs(a.torque), 1.0):
        return False
    if abs(max(a.shift_remaining, 0.0) - max(b.shift_remaining, 0.0)) > 1e-9:
        return False
    # the time since the last shift matters only until the hold time has passed
    return abs(min(a.since_shift, GEAR_HOLD_TIME) - min(b.since_shift, GEAR_HOLD_TIME)) <= 1e-9
