"""A quick gear schedule for a lap: the two-label dynamic programme (a heuristic).

Kept for the gearing study (:mod:`lapsim.studies.gearing`), which drives every candidate
gearing on a schedule of its own and cannot yet afford the exact programme
(:mod:`lapsim.simulate.gears`, seconds to minutes a lap) per candidate; ``setup shifts`` and
``gears="optimal"`` use the exact one.

A dynamic programme over (point, gear), forward from the start of the driving pass. Each
cell keeps two states of the car arriving at that point in that gear, not shifting: the
fastest (the earliest on a tie) and the earliest (the fastest on a tie). From each state the
car either stays in its gear for one segment (one
:func:`lapsim.simulate.driving.drive_step`) or starts a shift up or down, which runs
without drive torque for the shift time and arrives in the next gear a few points later. No
shift reverses the previous one sooner than :data:`lapsim.simulate.gear_rules.GEAR_HOLD_TIME`
after it began. Two states per cell are a heuristic, not an exact optimum: a state that is
neither the fastest nor the earliest can be the better one.

Which shifts are tried: an up-shift from every state that is driving (not braking) and whose
next gear is above idle; a down-shift from every state whose lower gear is below the rev
limit and which is braking, cornering at the limit or has more drive force in the lower
gear. The flying lap starts from the kernel's first state and is not repeated.
"""

from __future__ import annotations

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.codes import Limit
from lapsim.simulate.driving import drive_step
from lapsim.simulate.gear_rules import can_shift_down, can_shift_up, may_shift
from lapsim.vehicle.powertrain import below_idle, engine_speed_from_road_speed, gear_force
from lapsim.vehicle.table import gear_ratio

#: A cell's state (see optimal_schedule): the car arriving at a point in a gear, not shifting.
CELL_DTYPE = np.dtype(
    [
        ("speed", np.float64),  # [m s^-1]
        ("torque", np.float64),  # delivered engine torque [N m]
        ("time", np.float64),  # since the start of the pass [s]
        ("since", np.float64),  # since the last shift began [s]
        ("last_dir", np.float64),  # direction of the last shift: +1, -1, 0 none
        ("dt_prev", np.float64),  # previous step's time [s]
    ]
)
#: Where a cell's state came from: the point, gear and label of its parent.
FROM_DTYPE = np.dtype([("point", np.int64), ("gear", np.int64), ("label", np.int64)])
#: States kept per (point, gear): the fastest and the earliest.
LABELS = 2


@njit(cache=True, nogil=True)
def _offer(cells, count, back_from, q, g, state, q0, g0, l0):
    """Offer a state to cell (q, g): label 0 keeps the fastest (the earliest on a tie),
    label 1 the earliest (the fastest on a tie). The first state offered takes both."""
    speed = state.speed
    time = state.time
    first = count[q, g] == 0
    for label in range(LABELS):
        if not first:
            cur = cells[q, g, label]
            faster = speed > cur.speed * (1.0 + 1e-12)
            as_fast = speed >= cur.speed * (1.0 - 1e-12)
            earlier = time < cur.time - 1e-12
            as_early = time <= cur.time + 1e-12
            if label == 0:
                better = faster or (as_fast and earlier)
            else:
                better = earlier or (as_early and faster)
            if not better:
                continue
        cells[q, g, label] = state
        origin = back_from[q, g, label]
        origin.point = q0
        origin.gear = g0
        origin.label = l0
    count[q, g] = LABELS


@njit(cache=True, nogil=True, inline="always")
def _same(cells, q, g, a, b):
    x, y = cells[q, g, a], cells[q, g, b]
    return (
        x.speed == y.speed
        and x.torque == y.torque
        and x.time == y.time
        and x.since == y.since
        and x.last_dir == y.last_dir
        and x.dt_prev == y.dt_prev
    )


@njit(cache=True, nogil=True)
def _shift(p, tab, curvature, seg, back, n, start, steps, q, gear, state, target, out):
    """Drive the shift from cell ``q`` in ``gear`` to ``target``, no drive torque, until its
    time is over; fills ``out`` with the state after it and returns the cell it ends at
    (``-1`` if it would run past the end of the pass)."""
    v = state.speed
    torque = state.torque
    dt_prev = state.dt_prev
    time = state.time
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
    out.speed = v
    out.torque = torque
    out.time = time
    out.since = since
    out.last_dir = 1.0 if target > gear else -1.0
    out.dt_prev = dt_prev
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
    cells = np.zeros((steps + 1, n_gears, LABELS), dtype=CELL_DTYPE)
    count = np.zeros((steps + 1, n_gears), dtype=np.int64)
    back_from = np.zeros((steps + 1, n_gears, LABELS), dtype=FROM_DTYPE)  # set when offered
    # the first state, a candidate, a shift's end; read as scratch[k] where they are used:
    # numba keeps no reference to an array for a record taken from it, and frees the array
    # after its last use in the function
    scratch = np.zeros(3, dtype=CELL_DTYPE)
    scratch[0].speed = speed
    scratch[0].torque = torque
    scratch[0].since = 1e9
    scratch[0].dt_prev = dt_prev
    _offer(cells, count, back_from, 0, gear, scratch[0], -1, -1, -1)
    radius = p.wheel_radius
    for q in range(steps):
        cand, after = scratch[1], scratch[2]
        i = (start + q) % n
        j = (i + 1) % n
        for g in range(n_gears):
            for label in range(count[q, g]):
                if label == 1 and _same(cells, q, g, 0, 1):
                    continue
                s = cells[q, g, label]
                v = s.speed
                st = drive_step(
                    p,
                    tab,
                    v,
                    s.torque,
                    s.dt_prev,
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
                last_dir = int(s.last_dir)
                since = s.since
                up_ok = may_shift(last_dir, since, 1)
                can_down = may_shift(last_dir, since, -1) and can_shift_down(p, tab, v, g)
                # stay: always, except below idle when a down-shift is possible
                if v + st.speed > 1e-9 and not (idle_low and can_down):
                    cand.speed = st.speed
                    cand.torque = st.torque
                    cand.time = s.time + st.dt
                    cand.since = since + st.dt
                    cand.last_dir = last_dir
                    cand.dt_prev = st.dt if st.dt > 0.0 else s.dt_prev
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
            if cells[steps, g, label].time < best_time:
                best_time = cells[steps, g, label].time
                best_g = g
                best_l = label
    schedule = np.full(n, gear, dtype=np.int64)
    if best_g < 0:
        return schedule, np.inf
    q = steps
    g = best_g
    label = best_l
    while q > 0:
        origin = back_from[q, g, label]
        q0, g0, l0 = origin.point, origin.gear, origin.label
        for k in range(q0, q):
            schedule[(start + k) % n] = g  # the gear to be in, or the shift's target
        q, g, label = q0, g0, l0
    return schedule, best_time
