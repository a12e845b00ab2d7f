"""The driving pass of the lap simulation: stepped in time with the powertrain state.

Gear (the driver model of :func:`choose_gear`, or a given schedule), shifts in progress (no
drive torque, lasting exactly the shift time), engine speed, throttle and the delivered torque
with a first-order lag on its build-up, the rev limit, and traction from the car's limit
envelope (:mod:`lapsim.vehicle.envelope`). The speed is the smaller of what the car can reach
and the braking pass's profile, so it never exceeds the speed bound. Compiled ``nogil`` with
numba; ``p`` and ``tab`` are the car's numbers and flat table (:mod:`lapsim.vehicle.table`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.codes import Limit, Status
from lapsim.simulate.drive_state import (
    DriveState,
    advance,
    log_state,
    record_step,
    same_as_logged,
)
from lapsim.simulate.drive_state import (  # the exact gear programme's, from here
    same_state as same_state,
)
from lapsim.simulate.gear_rules import (
    GEAR_HOLD_TIME,
    can_shift_down,
    can_shift_up,
    may_shift,
)
from lapsim.vehicle.envelope import brake_force_in, drive_force_in, envelope_cell, resistance_in
from lapsim.vehicle.powertrain import (
    at_rev_limit,
    below_idle,
    engine_speed_from_road_speed,
    engine_speed_in_gear,
    gear_force,
    limiter_torque,
    rev_limit_speed,
    wheel_force,
)
from lapsim.vehicle.response import lags, torque_build_up
from lapsim.vehicle.table import gear_ratio

#: A down-shift for drive force needs this much more of it in the lower gear. [-]
GEAR_HYSTERESIS = 0.02
#: A down-shift must leave the engine at most this share of the rev limit, so that a short
#: lift does not end in an up-shift at the limiter moments later. [-]
DOWNSHIFT_REV_SHARE = 0.95
#: No up-shift when the car must brake within this many shift distances (v * shift time):
#: the shift would cost its time without drive and gain nothing after it. [-]
UPSHIFT_LOOKAHEAD = 2.0


class Step(NamedTuple):
    """What one step of the driving pass gives."""

    speed: float  # at the end of the segment [m s^-1]
    torque: float  # delivered engine torque after it [N m]
    dt: float  # time to drive the segment [s]
    limit: int  # a Limit
    throttle: float  # [-]
    brake: float  # [-]
    torque_used: float  # engine torque the step needs [N m]
    engine_speed: float  # [rad s^-1]


@njit(cache=True, nogil=True)
def best_gear(p, tab, speed):
    """Index of the gear with the most drive force at a speed (within idle and rev limit)."""
    best = -1
    best_force = -1.0
    n_gears = p.layout.n_gears
    for g in range(n_gears):
        w = engine_speed_from_road_speed(speed, gear_ratio(p, tab, g), p.wheel_radius)
        if at_rev_limit(p, w) or below_idle(p, w, g):
            continue
        force = gear_force(p, tab, speed, g)
        if force > best_force:
            best_force = force
            best = g
    if best < 0:
        # over the rev limit in every gear (top gear) or below idle in every gear (first)
        w_top = engine_speed_from_road_speed(speed, gear_ratio(p, tab, n_gears - 1), p.wheel_radius)
        best = n_gears - 1 if w_top >= p.idle else 0
    return best


@njit(cache=True, nogil=True)
def start_state_in(p, tab, speed, gear):
    """The state of a car at ``speed`` in ``gear`` with the full-load torque delivered."""
    torque = limiter_torque(p, tab, engine_speed_in_gear(p, tab, speed, gear))
    return DriveState(speed, gear, torque, 0.0, 0, 0.0, 1e9, 0, 0.1)


@njit(cache=True, nogil=True)
def start_state(p, tab, speed):
    """The state of a car at ``speed`` in its best gear with the full-load torque delivered."""
    return start_state_in(p, tab, speed, best_gear(p, tab, speed))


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
    p, tab, v, t_del, dt_prev, kappa, ds, v_back_next, gear, shift_left, throttle_cap, brake_min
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
    ratio = gear_ratio(p, tab, gear)
    force_tol = 1e-9 * mass * p.gravity  # below this a force is rounding noise [N]
    w = engine_speed_in_gear(p, tab, v, gear)
    # at the rev limiter the engine can hold the limit (the speed is capped below)
    t_full = limiter_torque(p, tab, w)
    t_target = t_full if throttle_cap >= 1.0 else t_full * max(throttle_cap, 0.0)
    # --- what the car can reach -------------------------------------------------------------
    cell = envelope_cell(p, tab, v, v * v * abs(kappa))
    res = resistance_in(p, tab, v, cell)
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
    v_cap = v_back_next
    rev_binds = False
    if not shifting:
        v_rev = rev_limit_speed(p, tab, gear)
        if v_rev <= v_cap:
            v_cap = v_rev
            rev_binds = True
    v2 = v * v - 2.0 * ds * res / mass
    if not rev_binds and v2 >= v_cap * v_cap:
        # coasting already reaches the cap: whatever the drive force, the step ends on it
        v_next = v_cap
        f_req = mass * (v_next * v_next - v * v) / (2.0 * ds) + res
        limit = Limit.BRAKING if f_req < -force_tol else Limit.CORNERING
        t_avail = 0.0
    else:
        f_traction = drive_force_in(p, tab, cell)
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
            f_drive = min(f_engine, f_traction)
            v2 = v * v + 2.0 * ds * (drive * f_drive - res) / mass
            v_next = math.sqrt(v2) if v2 > 0.0 else 0.0
            if v + v_next > 1e-9:
                dt_est = 2.0 * ds / (v + v_next)
        if coast > 0.0:
            limit = Limit.SHIFT
        elif f_traction < f_engine:
            limit = Limit.TRACTION
        else:
            limit = Limit.POWER
        if v_next >= v_cap:
            v_next = v_cap
            f_req = mass * (v_next * v_next - v * v) / (2.0 * ds) + res
            if rev_binds:
                limit = Limit.REV
            else:
                limit = Limit.BRAKING if f_req < -force_tol else Limit.CORNERING
        else:
            f_req = mass * (v_next * v_next - v * v) / (2.0 * ds) + res
    held = False
    if brake_min > 0.0 and f_req > -brake_min * p.brake_force:
        # the driver's foot is still on the brake (or already on it): at least brake_min,
        # as much as the tyres allow
        f_brake = min(brake_min * p.brake_force, brake_force_in(p, tab, cell))
        v2 = v * v - 2.0 * ds * (f_brake + res) / mass
        v_held = math.sqrt(v2) if v2 > 0.0 else 0.0
        # (at the tyres' limit the pedal may ask more than the step already brakes)
        held = True
        if v_held < v_next:
            v_next = v_held
            f_req = -f_brake
            limit = Limit.DRIVER
    elif throttle_cap < 1.0 and limit == Limit.POWER:
        limit = Limit.DRIVER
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
        if limit in (Limit.POWER, Limit.REV, Limit.DRIVER, Limit.SHIFT):
            # pedal floored, or as far as the driver has pressed it yet; the delivered
            # torque may still be building up, the rev limiter cuts it, or the shift that
            # ends in this step leaves only part of it to drive
            throttle = min(max(throttle_cap, 0.0), 1.0)
        elif t_full > 0.0:
            throttle = min(max(t_used / t_full, 0.0), 1.0)
        # the limiter cuts the torque the engine gives, not the throttle or the boost built
        # up behind it: that torque is back as soon as the next gear is in
        t_del = max(t_used, t_avail) if limit == Limit.REV else t_used
    dt = 2.0 * ds / (v + v_next) if v + v_next > 1e-9 else 0.0
    return Step(v_next, t_del, dt, limit, throttle, brake, t_used, w)


@njit(cache=True, nogil=True)
def _holds_gear(p, tab, speed, gear, force):
    """Whether a car at ``speed`` down-shifted into ``gear`` could stay in it until the shift
    back up is allowed (:data:`GEAR_HOLD_TIME`): at full drive ``force`` [N] with no
    resistance, the quickest it can, it must not reach the rev limit sooner. (Otherwise it
    would wait on the limiter, the torque of the next gear out of reach.)"""
    v_rev = rev_limit_speed(p, tab, gear)
    return (v_rev - speed) * p.mass >= force * (GEAR_HOLD_TIME + p.shift_time)


@njit(cache=True, nogil=True, inline="always")
def gear_wanted(p, tab, s):
    """The gear the driver model wants for the next step, from the state ``s`` (not
    shifting): ``(gear, up)``, ``up`` whether it is an up-shift that the caller still checks
    against the braking ahead (:data:`UPSHIFT_LOOKAHEAD`).

    Up a gear as soon as it gives more drive force, or at the limiter; down a gear below idle,
    or for more drive force (by :data:`GEAR_HYSTERESIS`) where the lower gear leaves the
    engine below :data:`DOWNSHIFT_REV_SHARE` of the rev limit and can be held until the
    hold time has passed; every shift within the rules of :mod:`lapsim.simulate.gear_rules`.
    """
    gear = s.gear
    speed = s.speed
    lay = p.layout
    w_cur = engine_speed_from_road_speed(speed, gear_ratio(p, tab, gear), p.wheel_radius)
    if can_shift_up(p, tab, speed, gear) and may_shift(s.last_dir, s.since_shift, 1):
        if at_rev_limit(p, w_cur):
            return gear + 1, True
        # (below the gears' force crossing the next gear cannot give more)
        if speed >= tab[lay.up_from + gear] and gear_force(p, tab, speed, gear + 1) > gear_force(
            p, tab, speed, gear
        ):
            return gear + 1, True
    if gear > 0 and may_shift(s.last_dir, s.since_shift, -1):
        if below_idle(p, w_cur, gear):
            return gear - 1, False
        w_down = engine_speed_from_road_speed(speed, gear_ratio(p, tab, gear - 1), p.wheel_radius)
        if (
            speed <= tab[lay.down_below + gear]
            and w_down < DOWNSHIFT_REV_SHARE * p.rev_limit
            and can_shift_down(p, tab, speed, gear)
        ):
            f_down = gear_force(p, tab, speed, gear - 1)
            f_cur = gear_force(p, tab, speed, gear)
            if f_down > f_cur * (1.0 + GEAR_HYSTERESIS) and _holds_gear(
                p, tab, speed, gear - 1, f_down
            ):
                return gear - 1, False
    return gear, False


@njit(cache=True, nogil=True)
def begin_shift(p, s, target):
    """The state for the next step: unchanged if ``target`` (0 = first; < 0 none) is the gear
    engaged, else a shift one gear towards it begun."""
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


@njit(cache=True, nogil=True, inline="always")
def choose_gear(p, tab, s, back, seg, j, closed):
    """The state for the next step with the driver model's gear (:func:`gear_wanted`): an
    up-shift only if the car keeps accelerating for a while after it (no braking within
    :data:`UPSHIFT_LOOKAHEAD` shift distances from point ``j``)."""
    target, up = gear_wanted(p, tab, s)
    if up and braking_ahead(
        back, seg, j, s.speed, UPSHIFT_LOOKAHEAD * s.speed * p.shift_time, closed
    ):
        target = s.gear
    return begin_shift(p, s, target)


@njit(cache=True, nogil=True, inline="always")
def drive_point(p, tab, curvature, seg, back, closed, schedule, i, j, s):
    """Drive the segment from point ``i`` to ``j`` from state ``s``: the gear for it (the
    ``schedule``'s, or the driver model's, :func:`choose_gear`) unless a shift is in progress,
    then the step. Returns ``(state with the gear chosen, step, shifting)``."""
    if s.shift_remaining <= 0.0:
        if schedule.shape[0] > 0:
            s = begin_shift(p, s, schedule[i])
        else:
            s = choose_gear(p, tab, s, back, seg, j, closed)
    shifting = s.shift_remaining > 0.0
    st = drive_step(
        p,
        tab,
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
    return s, st, shifting


@njit(cache=True, nogil=True, _nrt=False)
def first_state(p, tab, curvature, seg, back, closed, schedule):
    """Where a pass starts and the state there: an open course from standstill; a closed lap
    at its slowest point of the braking profile, in the state the car arrives there in.
    Returns ``(start, state)``.

    A flying lap repeats its passes until the state at the start repeats, so any first state
    gives the same lap; the closer it is, the sooner. So the car drives up to the start first
    (:func:`_approach`): through the braking zone that ends there, and before it for the hold
    time and a second more, from the best gear with the full-load torque; it usually arrives
    in the flying lap's state, and one pass is enough.
    """
    if not closed:
        return 0, start_state(p, tab, 0.0)
    start = int(np.argmin(back))
    return start, _approach(p, tab, curvature, seg, back, start, schedule)


@njit(cache=True, nogil=True, _nrt=False)
def _approach(p, tab, curvature, seg, back, start, schedule):
    """The state in which the car reaches point ``start`` of a closed lap, driven from the
    beginning of the braking zone that ends there and ``GEAR_HOLD_TIME`` plus a second before
    it (at most a lap), where it is put in its best gear with the full-load torque."""
    n = back.shape[0]
    k = start
    covered = 0.0
    for _ in range(n - 1):  # back through the braking zone
        prev = k - 1 if k > 0 else n - 1
        if back[prev] <= back[k]:
            break
        covered += seg[prev]
        k = prev
    before = (GEAR_HOLD_TIME + 1.0) * back[k]
    most = 0.9 * np.sum(seg) - covered
    ahead = 0.0
    for _ in range(n - 1):
        if ahead >= before or ahead >= most:
            break
        prev = k - 1 if k > 0 else n - 1
        ahead += seg[prev]
        k = prev
    s = start_state(p, tab, back[k])
    if schedule.shape[0] > 0 and schedule[k] != s.gear:
        s = start_state_in(p, tab, back[k], schedule[k])
    i = k
    for _ in range(n):
        if i == start:
            return s
        j = i + 1 if i + 1 < n else 0
        s, st, shifting = drive_point(p, tab, curvature, seg, back, True, schedule, i, j, s)
        if s.speed + st.speed <= 1e-9:
            break  # stalled on the way: the lap itself will say so
        s = advance(s, st, shifting)
        i = j
    return start_state(p, tab, back[start])


@njit(cache=True, nogil=True, _nrt=False)
def forward_lap(p, tab, curvature, seg, back, closed, start, s, trace, log, compare, schedule):
    """One driving pass from point ``start`` in state ``s``; fills ``trace``.

    ``schedule`` is the gear to be in at each point (0 = first; a shift towards it begins
    where it differs from the gear engaged); an empty array lets :func:`choose_gear` pick the
    gears as it goes.

    ``log`` (:data:`~lapsim.simulate.drive_state.STATE_DTYPE`, one row per point) keeps the
    state at the start of each step. With ``compare`` (a repeat pass of a flying lap) the pass
    stops as soon as its state equals the previous pass's at the same point: from there on
    that pass's results stand.

    Returns ``(state at the end, status, synced)``.
    """
    n = back.shape[0]
    status = Status.OK
    steps = n if closed else n - 1
    i = start
    for _ in range(steps):
        j = i + 1 if i + 1 < n else 0
        if compare and same_as_logged(log, i, s):
            return s, status, True
        log_state(log, i, s)
        s, st, shifting = drive_point(p, tab, curvature, seg, back, closed, schedule, i, j, s)
        if s.speed + st.speed <= 1e-9:
            status = Status.STALLED
        record_step(trace, i, s, st, shifting)
        if status != Status.OK:
            break
        s = advance(s, st, shifting)
        i = j
    return s, status, False
