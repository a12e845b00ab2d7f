"""A gear schedule for a lap by dynamic programming: the global search of ``setup shifts``.

A dynamic programme over (point, gear), forward from the start of the driving pass. Each
cell keeps two states of the car arriving at that point in that gear, not shifting: the
fastest (the earliest on a tie) and the earliest (the fastest on a tie). From each state the
car either stays in its gear for one segment (one
:func:`lapsim.simulate.driving.drive_step`) or starts a shift up or down, which runs
without drive torque for the shift time (the step it ends in drives for the rest) and
arrives in the next gear a few points later. Shift time, the throttle lag after it, the rev
limit and idle are
all in the steps themselves, so the lap time decides where to shift, not a rule of thumb. A
driver constraint stays: no shift reverses the previous one sooner than
:data:`lapsim.simulate.gear_rules.GEAR_HOLD_TIME` after it began (no 3-2-3 within a second).

The least-time state at the end gives, back through the cells, the target gear at every
point; :func:`lapsim.simulate.driving.forward_lap` then drives the lap along it (the lap
time is the simulated lap's, not the programme's). Two states per cell are a heuristic, not
an exact optimum: a state that is neither the fastest nor the earliest can be the better
one, so the schedule is a global starting point that :mod:`lapsim.studies.shifts` refines.

Which shifts are tried: an up-shift from every state that is driving (not braking) and whose
next gear is above idle; a down-shift from every state whose lower gear is below the rev
limit and which is braking, cornering at the limit or has more drive force in the lower
gear. Its figures: ``docs/methods/shift-points.md``.
"""

from __future__ import annotations

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.codes import Limit
from lapsim.simulate.driving import drive_step
from lapsim.simulate.gear_rules import can_shift_down, can_shift_up, may_shift
from lapsim.vehicle.powertrain import below_idle, engine_speed_from_road_speed, gear_force
from lapsim.vehicle.table import gear_ratio

# the fields of a cell's state (see optimal_schedule)
_SPEED, _TORQUE, _TIME, _SINCE, _LAST_DIR, _DT_PREV = range(6)
_WIDTH = 6
#: States kept per (point, gear): the fastest and the earliest.
LABELS = 2


@njit(cache=True, nogil=True)
def _offer(cells, count, back_from, q, g, state, q0, g0, l0):
    """Offer a state to cell (q, g): label 0 keeps the fastest (the earliest on a tie),
    label 1 the earliest (the fastest on a tie). The first state offered takes both."""
    speed = state[_SPEED]
    time = state[_TIME]
    first = count[q, g] == 0
    for label in range(LABELS):
        if not first:
            cur = cells[q, g, label]
            faster = speed > cur[_SPEED] * (1.0 + 1e-12)
            as_fast = speed >= cur[_SPEED] * (1.0 - 1e-12)
            earlier = time < cur[_TIME] - 1e-12
            as_early = time <= cur[_TIME] + 1e-12
            if label == 0:
                better = faster or (as_fast and earlier)
            else:
                better = earlier or (as_early and faster)
            if not better:
                continue
        cells[q, g, label, :] = state
        back_from[q, g, label, 0] = q0
        back_from[q, g, label, 1] = g0
        back_from[q, g, label, 2] = l0
    count[q, g] = LABELS


@njit(cache=True, nogil=True, inline="always")
def _same(cells, q, g, a, b):
    differ = 0
    for f in range(_WIDTH):
        differ += cells[q, g, a, f] != cells[q, g, b, f]
    return differ == 0


@njit(cache=True, nogil=True)
def _shift(p, tab, curvature, seg, back, n, start, steps, q, gear, state, target, out):
    """Drive the shift from cell ``q`` in ``gear`` to ``target``, no drive torque, until its
    time is over; fills ``out`` with the state after it and returns the cell it ends at
    (``-1`` if it would run past the end of the pass)."""
    v = state[_SPEED]
    torque = state[_TORQUE]
    dt_prev = state[_DT_PREV]
    time = state[_TIME]
    since = 0.0
    remaining = p.shift_time
    k = q
    while remaining > 0.0:
        if k >= steps:
            return -1
        i = (start + k) % n
        j = (i + 1) % n
        st = drive_step(
            p, tab, v, torque, dt_prev, curvature[i], seg[i], back[j], target, remaining, 1.0, 0.0
        )
        if v + st.speed <= 1e-9:
            return -1  # stalled
        time += st.dt
        since += st.dt
        remaining -= st.dt
        v = st.speed
        torque = st.torque
        if st.dt > 0.0:
            dt_prev = st.dt
        k += 1
    out[_SPEED] = v
    out[_TORQUE] = torque
    out[_TIME] = time
    out[_SINCE] = since
    out[_LAST_DIR] = 1.0 if target > gear else -1.0
    out[_DT_PREV] = dt_prev
    return k


@njit(cache=True, nogil=True)
def optimal_schedule(p, tab, curvature, seg, back, closed, start, speed, gear, torque, dt_prev):
    """The target gear at every point for the least lap time from the given start.

    The pass starts at point ``start`` with ``speed`` [m/s], ``gear`` (0 = first), delivered
    ``torque`` [N m] and the previous step's time ``dt_prev`` [s], not shifting; ``back`` is
    the braking pass's profile. Returns ``(schedule, time)``: the gear to be in (or to shift
    to) at each point, and the driving pass's time along it [s] (``inf`` if every way stalls).
    """
    n = curvature.shape[0]
    steps = n if closed else n - 1
    n_gears = p.layout.n_gears
    cells = np.zeros((steps + 1, n_gears, LABELS, _WIDTH))
    count = np.zeros((steps + 1, n_gears), dtype=np.int64)
    back_from = np.full((steps + 1, n_gears, LABELS, 3), -1, dtype=np.int64)
    first = np.zeros(_WIDTH)
    first[_SPEED] = speed
    first[_TORQUE] = torque
    first[_SINCE] = 1e9
    first[_DT_PREV] = dt_prev
    _offer(cells, count, back_from, 0, gear, first, -1, -1, -1)
    cand = np.zeros(_WIDTH)
    after = np.zeros(_WIDTH)
    radius = p.wheel_radius
    for q in range(steps):
        i = (start + q) % n
        j = (i + 1) % n
        for g in range(n_gears):
            for label in range(count[q, g]):
                if label == 1 and _same(cells, q, g, 0, 1):
                    continue
                s = cells[q, g, label]
                v = s[_SPEED]
                st = drive_step(
                    p,
                    tab,
                    v,
                    s[_TORQUE],
                    s[_DT_PREV],
                    curvature[i],
                    seg[i],
                    back[j],
                    g,
                    0.0,
                    1.0,
                    0.0,
                )
                w = engine_speed_from_road_speed(v, gear_ratio(p, tab, g), radius)
                idle_low = below_idle(p, w, g)
                last_dir = int(s[_LAST_DIR])
                since = s[_SINCE]
                up_ok = may_shift(last_dir, since, 1)
                can_down = may_shift(last_dir, since, -1) and can_shift_down(p, tab, v, g)
                # stay: always, except below idle when a down-shift is possible
                if v + st.speed > 1e-9 and not (idle_low and can_down):
                    cand[_SPEED] = st.speed
                    cand[_TORQUE] = st.torque
                    cand[_TIME] = s[_TIME] + st.dt
                    cand[_SINCE] = since + st.dt
                    cand[_LAST_DIR] = last_dir
                    cand[_DT_PREV] = st.dt if st.dt > 0.0 else s[_DT_PREV]
                    _offer(cells, count, back_from, q + 1, g, cand, q, g, label)
                slowing = st.limit == Limit.BRAKING
                # up: while driving, into a gear above idle
                if up_ok and not slowing and can_shift_up(p, tab, v, g):
                    k = _shift(p, tab, curvature, seg, back, n, start, steps, q, g, s, g + 1, after)
                    if k >= 0:
                        _offer(cells, count, back_from, k, g + 1, after, q, g, label)
                # down: braking, cornering at the limit, or more force in the lower gear
                if can_down and (
                    slowing
                    or st.limit == Limit.CORNERING
                    or idle_low
                    or gear_force(p, tab, v, g - 1) > gear_force(p, tab, v, g)
                ):
                    k = _shift(p, tab, curvature, seg, back, n, start, steps, q, g, s, g - 1, after)
                    if k >= 0:
                        _offer(cells, count, back_from, k, g - 1, after, q, g, label)
    # the least time at the end, then back through the cells
    best_g = -1
    best_l = -1
    best_time = np.inf
    for g in range(n_gears):
        for label in range(count[steps, g]):
            if cells[steps, g, label, _TIME] < best_time:
                best_time = cells[steps, g, label, _TIME]
                best_g = g
                best_l = label
    schedule = np.full(n, gear, dtype=np.int64)
    if best_g < 0:
        return schedule, np.inf
    q = steps
    g = best_g
    label = best_l
    while q > 0:
        q0 = back_from[q, g, label, 0]
        g0 = back_from[q, g, label, 1]
        l0 = back_from[q, g, label, 2]
        for k in range(q0, q):
            schedule[(start + k) % n] = g  # the gear to be in, or the shift's target
        q, g, label = q0, g0, l0
    return schedule, best_time
