"""The least-time gear schedule of a lap: an exact dynamic programme over the kernel's steps.

Forward over the points of the driving pass, each point holds, per gear, the Pareto front of
the states of the car arriving there not shifting: (time, speed, delivered torque, previous
step's time, time since the last shift and its direction). From each state the car either
stays in gear for one segment or begins a shift up or down one gear, which runs without drive
torque for the shift time (the step in which it ends drives in the new gear for the rest) and
arrives in the new gear some points later. Every step is the kernel's own
:func:`lapsim.simulate.driving.drive_step`, taken exactly as
:func:`lapsim.simulate.driving.forward_lap` takes it on a schedule, so the schedule's lap in
the lap simulation is the programme's lap (to rounding, 1e-14 s measured).

A state is dropped only when another at the same point and gear is no later, no slower, has
no less delivered torque and no longer previous step (the throttle lag's first estimate: a
shorter one builds more torque), both within :data:`ROUNDING`, or both torques built up
(:data:`SETTLED`), and is held by no driver's rule the other is free of; the argument, where
it holds and what it leaves open: ``docs/methods/shift-points.md``.

The decisions are the ones a driver's schedule can ask for (:func:`lapsim.simulate.driving.
follow_schedule`), with the driver's rules: no shift reverses the previous one sooner than
:data:`lapsim.simulate.gear_rules.GEAR_HOLD_TIME` after it began, a shift begins at least
``interval`` after the previous one (:data:`lapsim.simulate.gear_rules.SHIFT_GAP`, or a human
driver's longer ``shift_interval``), no down-shift into a gear above the rev limit, no
up-shift into a gear below idle (:mod:`lapsim.simulate.gear_rules`).

A flying lap starts where the kernel starts it, at the slowest point of the braking profile,
where the car arrives braking. The programme runs from there in every gear the car can be
in at that speed at once, the lap free to end in any gear; if the best lap arrives as it
began it is periodic and the answer, else the programme runs again bound to arrive in the
gear it began in (for its first and its last gear), from the state it arrives in until that
state repeats (:data:`MAX_ROUNDS`): the lap the lap simulation converges to on its schedule.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.driving import DriveState, drive_step, same_state, start_state
from lapsim.simulate.gear_rules import GEAR_HOLD_TIME, SHIFT_GAP, can_shift_down, can_shift_up
from lapsim.vehicle.powertrain import (
    at_rev_limit,
    below_idle,
    engine_speed_from_road_speed,
    engine_speed_in_gear,
    limiter_torque,
)
from lapsim.vehicle.response import lags
from lapsim.vehicle.table import gear_ratio

if TYPE_CHECKING:
    from lapsim.simulate.drivability import DriverLimits
    from lapsim.track.path import Path
    from lapsim.vehicle.config import Vehicle

#: Programmes at most for a flying lap's start state to repeat.
MAX_ROUNDS = 6
#: Delivered torques and previous steps' times this close (relative) count as equal when one
#: state is compared with another: differences of rounding, which change the lap by far less
#: than a nanosecond. [-]
ROUNDING = 1e-6
#: A delivered torque within this share of the full-load torque counts as built up: two
#: such states are compared on time and speed alone. [-]
SETTLED = 1e-3
#: States a front holds before it grows (it grows as needed: nothing is capped).
_FRONT_START = 16


class Rules(NamedTuple):
    """A driver's rules for the schedule (0: none)."""

    hold: float  # no shift reverses the last sooner than this after it began [s]
    interval: float  # no shift begins sooner than this after the last began [s]


#: Every state the programme kept, one row a state (see :func:`_programme`).
LABEL_DTYPE = np.dtype(
    [
        ("time", np.float64),  # since the start of the pass [s]
        ("speed", np.float64),  # [m s^-1]
        ("torque", np.float64),  # delivered engine torque [N m]
        ("dt_prev", np.float64),  # previous step's time [s]
        ("since", np.float64),  # time since the last shift began [s]
        ("last_dir", np.int64),  # direction of the last shift: +1, -1, 0 none
        ("gear", np.int64),  # 0 = first
        ("point", np.int64),  # step of the pass it arrives at (0 = the pass's first point)
        ("parent", np.int64),  # the state it came from (-1: the first)
        ("shift_left", np.float64),  # a pass that ends in a shift: its time still to run [s]
        ("shift_elapsed", np.float64),  # ... and its time run [s]
        ("held", np.bool_),  # a driver's rule forbids a shift it could begin (see _held)
        ("settled", np.bool_),  # its delivered torque is the full-load torque (SETTLED)
    ]
)


class Plan(NamedTuple):
    """What :func:`_programme` finds from one start state."""

    schedule: np.ndarray  # gear to be in (or shift to) at each point, 0 = first
    time: float  # the pass's time on it [s] (inf: every way stalls)
    begin: DriveState  # the state the pass starts in
    end: DriveState  # the state at the end of the pass
    shift_clock: np.ndarray  # when each shift of the pass begins [s]
    shift_dir: np.ndarray  # and its direction (+1 up, -1 down)
    kept: int  # states kept
    widths: np.ndarray  # states at each step of the pass, all gears


class GearPlan(NamedTuple):
    """The least-time schedule of a lap (:func:`least_time_schedule`)."""

    gears: np.ndarray  # one gear per point, 1 = first
    time: float  # the lap time on it [s]
    rounds: int  # programmes run (a flying lap: until its start state repeats)
    periodic: bool  # the last programme's end state is its start state (always, open)
    certified: bool  # no schedule, the driver's rules or not, is faster (with certify)
    bound: float  # the least time without the driver's rules (with certify; else nan) [s]
    kept: int  # states kept by the last programme
    widths: np.ndarray  # its states at each step of the pass, all gears


@njit(cache=True, nogil=True)
def _room(lab, used, need):
    """``lab`` with room for ``need`` more states after its first ``used`` (doubled until
    there is). Only :func:`_programme` grows its arrays, before a step: the functions it
    calls write into them and never replace them."""
    size = lab.shape[0]
    if used + need <= size:
        return lab
    while used + need > size:
        size *= 2
    new = np.empty(size, dtype=LABEL_DTYPE)
    for k in range(used):
        new[k] = lab[k]
    return new


@njit(cache=True, nogil=True)
def _wide(front, count, need):
    """``front`` with room for ``need`` more states in every slot and gear (see :func:`_room`)."""
    most = 0
    for r in range(count.shape[0]):
        for g in range(count.shape[1]):
            most = max(most, count[r, g])
    width = front.shape[2]
    if most + need <= width:
        return front
    while most + need > width:
        width *= 2
    wider = np.empty((front.shape[0], front.shape[1], width), dtype=np.int64)
    for r in range(count.shape[0]):
        for g in range(count.shape[1]):
            for k in range(count[r, g]):
                wider[r, g, k] = front[r, g, k]
    return wider


@njit(cache=True, nogil=True)
def _append(lab, used, time, speed, torque, dt_prev, since, last_dir, gear, point, parent):
    """Write a state into ``lab`` at ``used`` (:func:`_room` made room for it)."""
    row = lab[used]
    row.time = time
    row.speed = speed
    row.torque = torque
    row.dt_prev = dt_prev
    row.since = since
    row.last_dir = last_dir
    row.gear = gear
    row.point = point
    row.parent = parent
    row.shift_left = 0.0
    row.shift_elapsed = 0.0
    row.held = False
    row.settled = False


@njit(cache=True, nogil=True)
def _no_worse(lab, a, time, speed, torque, dt_prev, last_dir, held, settled, lagging):
    """Whether state ``a`` is at least as good as the one given: no later, no slower, no
    less torque and no longer previous step (where the torque lags, unless both have their
    full torque within :data:`SETTLED`; within :data:`ROUNDING`), and no driver's rule that
    forbids it a shift the other may begin (see :func:`_held`; which of two held states is
    freed first is not compared)."""
    if lab[a].time > time or lab[a].speed < speed:
        return False
    if (
        lagging
        and not (settled and lab[a].settled)
        and (
            lab[a].torque < torque * (1.0 - ROUNDING) or lab[a].dt_prev > dt_prev * (1.0 + ROUNDING)
        )
    ):
        return False
    return not lab[a].held or (held and lab[a].last_dir == last_dir)


@njit(cache=True, nogil=True)
def _held(p, tab, speed, gear, since, last_dir, rules):
    """Whether a driver's rule (:class:`Rules`) forbids a shift the car could otherwise
    begin here: any shift sooner than the interval after the last, or the reversal of a
    shift younger than the hold time."""
    if since < rules.interval:
        return True
    if since >= rules.hold or last_dir == 0:
        return False
    if last_dir > 0:
        return can_shift_down(p, tab, speed, gear)
    return can_shift_up(p, tab, speed, gear)


@njit(cache=True, nogil=True)
def _offer(
    p,
    tab,
    front,
    count,
    r,
    g,
    lab,
    used,
    time,
    speed,
    torque,
    dt_prev,
    since,
    last_dir,
    point,
    parent,
    lagging,
    rules,
):
    """Offer a state to the front of slot ``r`` and gear ``g``: kept unless a state there is
    no worse, and then every state it is no worse than is dropped. Returns ``(used,
    index)`` with ``index`` -1 if it was not kept (:func:`_room` and :func:`_wide` made
    room for it)."""
    held = _held(p, tab, speed, g, since, last_dir, rules)
    settled = torque >= full_torque(p, tab, speed, g) * (1.0 - SETTLED)
    m = count[r, g]
    for k in range(m):
        if _no_worse(
            lab, front[r, g, k], time, speed, torque, dt_prev, last_dir, held, settled, lagging
        ):
            return used, -1
    _append(lab, used, time, speed, torque, dt_prev, since, last_dir, g, point, parent)
    lab[used].held = held
    lab[used].settled = settled
    idx = used
    used += 1
    k = 0
    while k < m:
        b = front[r, g, k]
        if _no_worse(
            lab,
            idx,
            lab[b].time,
            lab[b].speed,
            lab[b].torque,
            lab[b].dt_prev,
            lab[b].last_dir,
            lab[b].held,
            lab[b].settled,
            lagging,
        ):
            m -= 1
            front[r, g, k] = front[r, g, m]
        else:
            k += 1
    front[r, g, m] = idx
    count[r, g] = m + 1
    return used, idx


@njit(cache=True, nogil=True)
def full_torque(p, tab, speed, gear):
    """The engine's full-load torque at ``speed`` in ``gear`` (0 = first: clutch slip up to
    the launch speed), held at the rev limit: what the torque lag builds up to. [N m]"""
    return limiter_torque(p, tab, engine_speed_in_gear(p, tab, speed, gear))


@njit(cache=True, nogil=True)
def _ring_size(p, curvature, seg, back, speed, steps):
    """Points a shift can span at most, plus room: the fronts kept ahead of the pass."""
    v_max = max(np.max(back), speed)
    ds_min = np.inf
    for k in range(seg.shape[0]):
        if 0.0 < seg[k] < ds_min:
            ds_min = seg[k]
    span = 1 if ds_min == np.inf else int(math.ceil(v_max * p.shift_time / ds_min))
    return min(span + 3, steps + 2)


class ShiftEnd(NamedTuple):
    """The state of a car in a shift (and after it, once ``remaining`` <= 0)."""

    speed: float  # [m s^-1]
    torque: float  # delivered engine torque, kept through the shift [N m]
    dt_prev: float  # previous step's time [s]
    time: float  # since the start of the pass [s]
    since: float  # since the shift began [s]
    remaining: float  # of the shift's time [s]
    elapsed: float  # of the shift's time [s]
    point: int  # step of the pass it is at
    stalled: bool  # the car stopped on the way


@njit(cache=True, nogil=True)
def _shift_run(p, tab, curvature, seg, back, start, steps, s, target, shared_only, fresh):
    """Drive the shift in state ``s`` into gear ``target`` (0 = first) as
    :func:`lapsim.simulate.driving.forward_lap` does, until its time has run (or the pass
    ends; ``fresh``: it has not begun, so a shift of no time still takes its one step). With
    ``shared_only``, also where the steps still coast the whole segment (no drive
    in either gear: the same steps for a shift up and down). Returns ``(shared, end)``."""
    n = curvature.shape[0]
    shared = s
    while s.point < steps and (fresh or s.remaining > 0.0):
        fresh = False
        i = (start + s.point) % n
        j = (i + 1) % n
        rem = s.remaining if s.remaining > 0.0 else 0.0
        st = drive_step(
            p,
            tab,
            s.speed,
            s.torque,
            s.dt_prev,
            curvature[i],
            seg[i],
            back[j],
            target,
            rem,
            1.0,
            0.0,
        )
        if s.speed + st.speed <= 1e-9:
            return shared, ShiftEnd(0.0, 0.0, 0.0, np.inf, 0.0, 0.0, 0.0, s.point, True)
        # a step no longer than the shift's time left coasts the whole segment (the driven
        # share is found from the coast's time, which is no longer than the step's)
        whole = st.dt <= rem
        s = ShiftEnd(
            st.speed,
            st.torque,
            st.dt if st.dt > 0.0 else s.dt_prev,
            s.time + st.dt,
            s.since + st.dt,
            s.remaining - st.dt if rem > 0.0 else s.remaining,
            s.elapsed + st.dt if rem > 0.0 else s.elapsed,
            s.point + 1,
            False,
        )
        if shared_only and whole:
            shared = s
        else:
            shared_only = False
    return shared, s


@njit(cache=True, nogil=True)
def _plan_of(lab, best, best_time, s0, start, n, closed, used, widths):
    """The :class:`Plan` that ends in state ``best`` of ``lab``: its schedule and shifts
    walked back to the first state.

    Every field of ``lab`` that :func:`_programme` returns is read here, in a function
    ``lab`` is passed to: numba keeps no reference to an array for the records read from
    it, so a function that owns the array (and frees it after its last use) must not read
    a record after it.
    """
    schedule = np.full(n, s0.gear, dtype=np.int64)
    if best < 0:
        return Plan(
            schedule, np.inf, s0, s0, np.zeros(0), np.zeros(0, dtype=np.int64), used, widths
        )
    # the schedule and its shifts, walked back from the best state to the first
    shifts = 0
    c = best
    while c >= 0:
        par = lab[c].parent
        if par >= 0 and lab[par].gear != lab[c].gear:
            shifts += 1
        c = par
    shift_clock = np.empty(shifts)
    shift_dir = np.empty(shifts, dtype=np.int64)
    c = best
    root = best
    while c >= 0:
        root = c
        par = lab[c].parent
        q0 = lab[par].point if par >= 0 else 0
        for k in range(q0, lab[c].point):
            schedule[(start + k) % n] = lab[c].gear
        if par >= 0 and lab[par].gear != lab[c].gear:
            shifts -= 1
            shift_clock[shifts] = lab[par].time
            shift_dir[shifts] = lab[c].gear - lab[par].gear
        c = par
    if not closed:
        schedule[n - 1] = schedule[n - 2]
    left = lab[best].shift_left
    end = DriveState(
        lab[best].speed,
        lab[best].gear,
        lab[best].torque,
        left,
        lab[best].last_dir if left > 0.0 else 0,
        lab[best].shift_elapsed if left > 0.0 else 0.0,
        lab[best].since,
        lab[best].last_dir,
        lab[best].dt_prev,
    )
    started = DriveState(
        s0.speed,
        lab[root].gear if lab[root].point == 0 else s0.gear,
        s0.torque,
        s0.shift_remaining,
        s0.shift_dir,
        s0.shift_elapsed,
        s0.since_shift,
        s0.last_dir,
        s0.dt_prev,
    )
    return Plan(schedule, best_time, started, end, shift_clock, shift_dir, used, widths)


@njit(cache=True, nogil=True)
def _programme(p, tab, curvature, seg, back, closed, start, s0, rules, end_gear, any_gear):
    """The least-time schedule of one pass from point ``start`` in state ``s0`` (a
    :class:`~lapsim.simulate.driving.DriveState`; it may be in the middle of a shift), with
    the driver's :class:`Rules`, ending in ``end_gear`` (or a shift into it; -1: any gear).
    With ``any_gear`` (``s0`` not shifting) the pass may start in any gear the car can be in
    at ``s0``'s speed, ``s0`` otherwise. Returns a :class:`Plan`."""
    n = curvature.shape[0]
    steps = n if closed else n - 1
    n_gears = p.layout.n_gears
    lagging = lags(p)
    ring = _ring_size(p, curvature, seg, back, s0.speed, steps)
    front = np.empty((ring, n_gears, _FRONT_START), dtype=np.int64)
    count = np.zeros((ring, n_gears), dtype=np.int64)
    lab = np.empty(4096, dtype=LABEL_DTYPE)
    used = 0
    best = -1
    best_time = np.inf
    widths = np.zeros(steps, dtype=np.int64)
    # the first state: the pass's start, or where the shift it starts in ends
    v, tq, dtp, time, since = s0.speed, s0.torque, s0.dt_prev, 0.0, s0.since_shift
    rem = s0.shift_remaining if s0.shift_remaining > 0.0 else 0.0
    elapsed = s0.shift_elapsed
    q = 0
    stalled = False
    while rem > 0.0 and q < steps:
        i = (start + q) % n
        j = (i + 1) % n
        st = drive_step(p, tab, v, tq, dtp, curvature[i], seg[i], back[j], s0.gear, rem, 1.0, 0.0)
        if v + st.speed <= 1e-9:
            stalled = True
            break
        rem -= st.dt
        elapsed += st.dt
        time += st.dt
        since += st.dt
        v, tq = st.speed, st.torque
        if st.dt > 0.0:
            dtp = st.dt
        q += 1
    if stalled:
        return Plan(
            np.full(n, s0.gear, dtype=np.int64),
            np.inf,
            s0,
            s0,
            np.zeros(0),
            np.zeros(0, dtype=np.int64),
            0,
            widths,
        )
    _append(lab, used, time, v, tq, dtp, since, s0.last_dir, s0.gear, q, -1)
    used = 1
    if q >= steps and end_gear in (-1, s0.gear):
        best, best_time = 0, time
        lab[0].shift_left = max(rem, 0.0)
        lab[0].shift_elapsed = elapsed
    else:
        front[q % ring, s0.gear, 0] = 0
        count[q % ring, s0.gear] = 1
        if any_gear and q == 0:
            for g in range(n_gears):
                w = engine_speed_from_road_speed(v, gear_ratio(p, tab, g), p.wheel_radius)
                if g == s0.gear or below_idle(p, w, g) or at_rev_limit(p, w):
                    continue
                _append(lab, used, time, v, tq, dtp, since, s0.last_dir, g, 0, -1)
                front[0, g, 0] = used
                count[0, g] = 1
                used += 1
    first = q
    for q in range(first, steps):
        r = q % ring
        i = (start + q) % n
        j = (i + 1) % n
        for g in range(n_gears):
            widths[q] += count[r, g]
        # each state here adds at most three (in gear, a shift up, a shift down)
        lab = _room(lab, used, 3 * widths[q])
        front = _wide(front, count, 3 * widths[q])
        for g in range(n_gears):
            k_label = 0
            while k_label < count[r, g]:
                a = front[r, g, k_label]
                k_label += 1
                v = lab[a].speed
                tq = lab[a].torque
                dtp = lab[a].dt_prev
                time = lab[a].time
                since = lab[a].since
                last = lab[a].last_dir
                # stay in gear for one segment
                st = drive_step(p, tab, v, tq, dtp, curvature[i], seg[i], back[j], g, 0.0, 1.0, 0.0)
                if v + st.speed > 1e-9:
                    dt_next = st.dt if st.dt > 0.0 else dtp
                    if q + 1 == steps:
                        if time + st.dt < best_time and end_gear in (-1, g):
                            _append(
                                lab,
                                used,
                                time + st.dt,
                                st.speed,
                                st.torque,
                                dt_next,
                                since + st.dt,
                                last,
                                g,
                                steps,
                                a,
                            )
                            best, best_time = used, time + st.dt
                            used += 1
                    else:
                        used, _ = _offer(
                            p,
                            tab,
                            front,
                            count,
                            (q + 1) % ring,
                            g,
                            lab,
                            used,
                            time + st.dt,
                            st.speed,
                            st.torque,
                            dt_next,
                            since + st.dt,
                            last,
                            q + 1,
                            a,
                            lagging,
                            rules,
                        )
                if since < rules.interval:
                    continue
                up = can_shift_up(p, tab, v, g) and not (last < 0 and since < rules.hold)
                down = can_shift_down(p, tab, v, g) and not (last > 0 and since < rules.hold)
                if not (up or down):
                    continue
                # the shift as forward_lap drives it; the steps without any drive are the
                # same for both directions, so they are driven once
                begin = ShiftEnd(v, tq, dtp, time, 0.0, p.shift_time, 0.0, q, False)
                shared, ends = _shift_run(
                    p,
                    tab,
                    curvature,
                    seg,
                    back,
                    start,
                    steps,
                    begin,
                    g + 1 if up else g - 1,
                    up and down,
                    True,
                )
                for direction in (1, -1):
                    if (direction > 0 and not up) or (direction < 0 and not down):
                        continue
                    if direction < 0 and up:
                        _, ends = _shift_run(
                            p,
                            tab,
                            curvature,
                            seg,
                            back,
                            start,
                            steps,
                            shared,
                            g - 1,
                            False,
                            shared.point == q,
                        )
                    if ends.stalled:
                        continue
                    target = g + direction
                    if ends.point >= steps:
                        if ends.time < best_time and end_gear in (-1, target):
                            _append(
                                lab,
                                used,
                                ends.time,
                                ends.speed,
                                ends.torque,
                                ends.dt_prev,
                                ends.since,
                                direction,
                                target,
                                steps,
                                a,
                            )
                            lab[used].shift_left = max(ends.remaining, 0.0)
                            lab[used].shift_elapsed = ends.elapsed
                            best, best_time = used, ends.time
                            used += 1
                    else:
                        used, _ = _offer(
                            p,
                            tab,
                            front,
                            count,
                            ends.point % ring,
                            target,
                            lab,
                            used,
                            ends.time,
                            ends.speed,
                            ends.torque,
                            ends.dt_prev,
                            ends.since,
                            direction,
                            ends.point,
                            a,
                            lagging,
                            rules,
                        )
            count[r, g] = 0
    return _plan_of(lab, best, best_time, s0, start, n, closed, used, widths)


@njit(cache=True, nogil=True)
def _repeats(a, b):
    """Whether a pass that starts in ``a`` and ends in ``b`` drives the same lap again."""
    if abs(a.dt_prev - b.dt_prev) > 1e-12 * max(a.dt_prev, 1e-9):
        return False
    return same_state(
        DriveState(a.speed, a.gear, a.torque, a.shift_remaining, a.shift_dir, 0.0, 0.0, 0, 0.0),
        DriveState(b.speed, b.gear, b.torque, b.shift_remaining, b.shift_dir, 0.0, 0.0, 0, 0.0),
    )


@njit(cache=True, nogil=True)
def _keeps(plan, rules, closed):
    """Whether the shifts of ``plan`` keep ``rules``; on a flying lap (``closed``), periodic,
    its last shift counts before its first too."""
    m = plan.shift_clock.shape[0]
    if m == 0:
        return True
    k0 = -1 if closed else 0
    for k in range(k0 + 1, m):
        prev = k - 1 if k > 0 else m - 1
        gap = plan.shift_clock[k] - plan.shift_clock[prev] + (plan.time if k == 0 else 0.0)
        reverses = plan.shift_dir[k] != plan.shift_dir[prev]
        if gap < rules.interval or (reverses and gap < rules.hold):
            return False
    return True


@njit(cache=True, nogil=True)
def _in_gear(p, tab, curvature, seg, back, start, s0, rules):
    """The least-time flying lap that starts at ``start`` in state ``s0`` and arrives there
    in the same gear, repeated from the state it arrives in until that repeats. Returns
    ``(plan, rounds, periodic)``."""
    plan = _programme(p, tab, curvature, seg, back, True, start, s0, rules, s0.gear, False)
    rounds = 1
    while rounds < MAX_ROUNDS and plan.time < np.inf:
        if _repeats(s0, plan.end) and _keeps(plan, rules, True):
            return plan, rounds, True
        s0 = plan.end
        plan = _programme(p, tab, curvature, seg, back, True, start, s0, rules, s0.gear, False)
        rounds += 1
    return plan, rounds, False


@njit(cache=True, nogil=True)
def flying_lap_plan(p, tab, curvature, seg, back, closed, rules):
    """The least-time schedule (0 = first) of a pass on the braking profile ``back`` with
    the driver's ``rules``: an open course from standstill; a closed lap from its slowest
    point, as the kernel starts it, arriving there as it began (periodic). Returns ``(plan,
    rounds, periodic)``."""
    if not closed:
        s0 = start_state(p, tab, 0.0)
        return _programme(p, tab, curvature, seg, back, closed, 0, s0, rules, -1, False), 1, True
    n = curvature.shape[0]
    start = int(np.argmin(back))
    before = start - 1 if start > 0 else n - 1
    # the car arrives at the slowest point braking on the profile: no torque, the profile's
    # last step (the next rounds start from the state the lap arrives in)
    dt_in = 2.0 * seg[before] / (back[before] + back[start])
    v = back[start]
    s0 = DriveState(v, 0, 0.0, 0.0, 0, 0.0, 1e9, 0, dt_in)
    # every gear at once, and the lap may end in any: no periodic lap is faster than this one,
    # and if it ends in the gear it began in, arriving as it began, it is periodic itself
    free = _programme(p, tab, curvature, seg, back, True, start, s0, rules, -1, True)
    if free.time == np.inf or (_repeats(free.begin, free.end) and _keeps(free, rules, True)):
        return free, 1, free.time < np.inf
    # else: the lap bound to arrive in the gear it began in, for both of those gears
    best, rounds, periodic = _in_gear(p, tab, curvature, seg, back, start, free.begin, rules)
    rounds += 1
    if free.end.gear != free.begin.gear:
        s1 = DriveState(v, free.end.gear, 0.0, 0.0, 0, 0.0, 1e9, 0, dt_in)
        plan, more, ok = _in_gear(p, tab, curvature, seg, back, start, s1, rules)
        rounds += more
        if plan.time < best.time:
            best, periodic = plan, ok
    return best, rounds, periodic


def least_time_schedule(
    path: Path, vehicle: Vehicle, driver: DriverLimits | None = None, *, certify: bool = False
) -> GearPlan:
    """The least-time gear schedule of ``vehicle`` on ``path`` (see the module text).

    With ``driver``, the programme drives the profile the driver's steering rate allows and
    begins no shift sooner than ``driver.shift_interval`` after the previous one; its
    pedal rates are not in the programme (the lap on the schedule, with them, is
    :func:`lapsim.simulate.driver.simulate_drivable`'s: see ``docs/methods/shift-points.md``).
    With ``certify``, the programme also runs without the driver's rules: that least time
    (``bound``) no schedule beats, and the schedule found is the least time for certain
    (``certified``) where it is no slower.
    """
    from lapsim.simulate.braking import backward_pass, speed_bound
    from lapsim.simulate.lap import kernel_arrays, packed

    car = packed(vehicle)
    p, tab = car.params, car.table
    curvature, seg = kernel_arrays(path)
    closed = bool(path.closed)
    bound = speed_bound(p, tab, curvature)
    rules = Rules(GEAR_HOLD_TIME, SHIFT_GAP)
    if driver is not None:
        from lapsim.simulate.driver import steering_cap

        cap = steering_cap(
            curvature, seg, float(vehicle.chassis.wheelbase), driver.steering_rate, closed
        )
        bound = np.minimum(bound, cap)
        rules = Rules(GEAR_HOLD_TIME, max(SHIFT_GAP, float(driver.shift_interval)))
    back = backward_pass(p, tab, curvature, seg, bound, closed)
    plan, rounds, periodic = flying_lap_plan(p, tab, curvature, seg, back, closed, rules)
    least, certified = math.nan, False
    if certify:
        free, more, _ = flying_lap_plan(p, tab, curvature, seg, back, closed, Rules(0.0, 0.0))
        rounds += more
        least = float(free.time)
        certified = bool(plan.time <= free.time)
    return GearPlan(
        plan.schedule + 1,
        float(plan.time),
        int(rounds),
        bool(periodic),
        certified,
        least,
        plan.kept,
        plan.widths,
    )


def keeps_rules(plan: Plan, rules: Rules, closed: bool) -> bool:
    """Whether the shifts of ``plan`` keep ``rules``; on a flying lap (``closed``), periodic,
    its last shift counts before its first too."""
    return bool(_keeps(plan, rules, closed))


#: The schedules :func:`named_schedule` knows: the driver model's gears, the programme's
#: (the command line's ``--gears``: lapsim.cli.options.GEAR_SCHEDULES).
SCHEDULES = ("driver", "optimal")


def named_schedule(
    name: str, path: Path, vehicle: Vehicle, driver: DriverLimits | None = None
) -> np.ndarray | None:
    """The gears (1 = first, one per point) that ``name`` stands for on ``path``: None for
    ``"driver"`` (the driver model chooses as it drives), the least-time schedule for
    ``"optimal"``."""
    from lapsim.errors import SimulationError

    if name == "driver":
        return None
    if name == "optimal":
        return least_time_schedule(path, vehicle, driver).gears
    raise SimulationError(f"gears must be one of {', '.join(SCHEDULES)} or an array, got {name!r}")
