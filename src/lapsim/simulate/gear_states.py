"""The state store of the least-time gear schedule (:mod:`lapsim.simulate.gears`): every
state its programme keeps, one row of :data:`LABEL_DTYPE` a state, the Pareto front of each
point and gear as indices into it, and the comparison that drops a state.

A state is dropped only when another at the same point and gear is no later, no slower, has
no less delivered torque and no longer previous step (the throttle lag's first estimate: a
shorter one builds more torque), both within :data:`ROUNDING`, or both torques built up
(:data:`SETTLED`), and is held by no driver's rule the other is free of (:func:`rule_holds`); the
argument, where it holds and what it leaves open: ``docs/methods/shift-points.md``. A state
is also not kept when it provably cannot be on a pass faster than one already known (its
time plus a lower bound on the rest above that pass's time: :func:`offer`'s ``limit``), or,
in the programme's quick first run that finds such a pass, when its front holds ``beam``
earlier states (:func:`offer`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.driving import DriveState
from lapsim.simulate.gear_rules import can_shift_down, can_shift_up
from lapsim.vehicle.powertrain import engine_speed_in_gear, limiter_torque

#: Delivered torques and previous steps' times this close (relative) count as equal when one
#: state is compared with another: differences of rounding, which change the lap by far less
#: than a nanosecond. [-]
ROUNDING = 1e-6
#: A delivered torque within this share of the full-load torque counts as built up: two
#: such states are compared on time and speed alone. [-]
SETTLED = 1e-3
#: States a front holds before it grows (it grows as needed: nothing is capped).
FRONT_START = 16


class Rules(NamedTuple):
    """A driver's rules for the schedule (0: none)."""

    hold: float  # no shift reverses the last sooner than this after it began [s]
    interval: float  # no shift begins sooner than this after the last began [s]


#: Every state the programme kept, one row a state (see :func:`lapsim.simulate.gears._programme`).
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
        ("held", np.bool_),  # a driver's rule forbids a shift it could begin (see rule_holds)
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


@njit(cache=True, nogil=True)
def room(lab, used, need):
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
def wide(front, count, need):
    """``front`` with room for ``need`` more states in every slot and gear (see :func:`room`)."""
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
def append(lab, used, time, speed, torque, dt_prev, since, last_dir, gear, point, parent):
    """Write a state into ``lab`` at ``used`` (:func:`room` made room for it)."""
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
def no_worse(lab, a, time, speed, torque, dt_prev, last_dir, held, settled, lagging):
    """Whether state ``a`` is at least as good as the one given: no later, no slower, no
    less torque and no longer previous step (where the torque lags, unless both have their
    full torque within :data:`SETTLED`; within :data:`ROUNDING`), and no driver's rule that
    forbids it a shift the other may begin (see :func:`rule_holds`; which of two held states is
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
def rule_holds(p, tab, speed, gear, since, last_dir, rules):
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
def offer(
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
    least_rest,
    limit,
    beam,
):
    """Offer a state to the front of slot ``r`` and gear ``g``: kept unless a state there is
    no worse, and then every state it is no worse than is dropped. Returns ``(used,
    index)`` with ``index`` -1 if it was not kept (:func:`room` and :func:`wide` made
    room for it).

    Not kept either: a state whose ``time`` plus ``least_rest``, a lower bound on the time
    the rest of the pass takes from it (:func:`lapsim.simulate.gear_bound.least_rest`),
    exceeds ``limit``, the time of a pass already known (inf: none), since it cannot be on
    a faster one; and with ``beam`` > 0 (the quick first run that finds such a pass, not
    exact) a state no earlier than the latest of ``beam`` others the front holds, which it
    then replaces."""
    if time + least_rest > limit:
        return used, -1
    held = rule_holds(p, tab, speed, g, since, last_dir, rules)
    settled = torque >= full_torque(p, tab, speed, g) * (1.0 - SETTLED)
    m = count[r, g]
    for k in range(m):
        if no_worse(
            lab, front[r, g, k], time, speed, torque, dt_prev, last_dir, held, settled, lagging
        ):
            return used, -1
    append(lab, used, time, speed, torque, dt_prev, since, last_dir, g, point, parent)
    lab[used].held = held
    lab[used].settled = settled
    idx = used
    used += 1
    k = 0
    while k < m:
        b = front[r, g, k]
        if no_worse(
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
    if 0 < beam <= m:
        latest = 0
        for k in range(1, m):
            if lab[front[r, g, k]].time > lab[front[r, g, latest]].time:
                latest = k
        if lab[front[r, g, latest]].time <= time:
            return used, -1
        front[r, g, latest] = idx
        return used, idx
    front[r, g, m] = idx
    count[r, g] = m + 1
    return used, idx


@njit(cache=True, nogil=True)
def full_torque(p, tab, speed, gear):
    """The engine's full-load torque at ``speed`` in ``gear`` (0 = first: clutch slip up to
    the launch speed), held at the rev limit: what the torque lag builds up to. [N m]"""
    return limiter_torque(p, tab, engine_speed_in_gear(p, tab, speed, gear))


@njit(cache=True, nogil=True)
def plan_of(lab, best, best_time, s0, start, n, closed, used, widths):
    """The :class:`Plan` that ends in state ``best`` of ``lab``: its schedule and shifts
    walked back to the first state.

    Every field of ``lab`` that the programme (:mod:`lapsim.simulate.gears`) returns is
    read here, in a function ``lab`` is passed to: numba keeps no reference to an array for
    the records read from it, so a function that owns the array (and frees it after its
    last use) must not read a record after it.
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
