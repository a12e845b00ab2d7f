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
shorter one builds more torque), both within
:data:`~lapsim.simulate.gear_states.ROUNDING`, or both torques built up
(:data:`~lapsim.simulate.gear_states.SETTLED`), and is held by no driver's rule the other is
free of (the state store: :mod:`lapsim.simulate.gear_states`); the argument, where it holds
and what it leaves open: ``docs/methods/shift-points.md``. Or when it cannot be on a pass
faster than one already found (:func:`_bounded`): a quick run that keeps only the
:data:`BEAM` earliest states of each front finds a pass, and the exact run keeps no state
whose time plus a lower bound on the rest of the pass (:mod:`lapsim.simulate.gear_bound`)
exceeds that pass's time. That drops nothing the least time needs; it only ends earlier
what the comparison would keep to the end (on fsg's minimum-curvature line half the states
were more than a second behind the earliest at their point).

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
from lapsim.simulate.gear_bound import SLACK, least_rest, rest_times, speed_ceiling
from lapsim.simulate.gear_rules import GEAR_HOLD_TIME, SHIFT_GAP, can_shift_down, can_shift_up
from lapsim.simulate.gear_shifts import ShiftEnd, shift_run
from lapsim.simulate.gear_states import (
    FRONT_START,
    LABEL_DTYPE,
    Plan,
    Rules,
    append,
    offer,
    plan_of,
    room,
    wide,
)
from lapsim.vehicle.powertrain import at_rev_limit, below_idle, engine_speed_from_road_speed
from lapsim.vehicle.response import lags
from lapsim.vehicle.table import gear_ratio

if TYPE_CHECKING:
    from lapsim.simulate.drivability import DriverLimits
    from lapsim.track.path import Path
    from lapsim.vehicle.config import Vehicle

#: Programmes at most for a flying lap's start state to repeat.
MAX_ROUNDS = 6
#: States a front keeps in the quick run that finds the pass the exact one must beat. [-]
BEAM = 2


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
def _ring_size(p, curvature, seg, back, speed, steps):
    """Points a shift can span at most, plus room: the fronts kept ahead of the pass."""
    v_max = max(np.max(back), speed)
    ds_min = np.inf
    for k in range(seg.shape[0]):
        if 0.0 < seg[k] < ds_min:
            ds_min = seg[k]
    span = 1 if ds_min == np.inf else int(math.ceil(v_max * p.shift_time / ds_min))
    return min(span + 3, steps + 2)


@njit(cache=True, nogil=True)
def _programme(
    p,
    tab,
    curvature,
    seg,
    back,
    closed,
    start,
    s0,
    rules,
    end_gear,
    any_gear,
    limit,
    beam,
    ceiling,
    rest,
):
    """The least-time schedule of one pass from point ``start`` in state ``s0`` (a
    :class:`~lapsim.simulate.driving.DriveState`; it may be in the middle of a shift), with
    the driver's :class:`Rules`, ending in ``end_gear`` (or a shift into it; -1: any gear).
    With ``any_gear`` (``s0`` not shifting) the pass may start in any gear the car can be in
    at ``s0``'s speed, ``s0`` otherwise. States that cannot make a pass faster than
    ``limit`` are not kept (on the speed ``ceiling`` of the pass and the ``rest`` of its
    time from each point: :mod:`lapsim.simulate.gear_bound`), and with ``beam`` > 0 a
    front keeps only its earliest (:func:`lapsim.simulate.gear_states.offer`). Returns
    ``(plan, above)``, a :class:`Plan` and whether a state was faster than the ceiling."""
    n = curvature.shape[0]
    steps = n if closed else n - 1
    n_gears = p.layout.n_gears
    lagging = lags(p)
    ring = _ring_size(p, curvature, seg, back, s0.speed, steps)
    front = np.empty((ring, n_gears, FRONT_START), dtype=np.int64)
    count = np.zeros((ring, n_gears), dtype=np.int64)
    lab = np.empty(4096, dtype=LABEL_DTYPE)
    used = 0
    best = -1
    best_time = np.inf
    widths = np.zeros(steps, dtype=np.int64)
    above = False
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
        stop = Plan(
            np.full(n, s0.gear, dtype=np.int64),
            np.inf,
            s0,
            s0,
            np.zeros(0),
            np.zeros(0, dtype=np.int64),
            0,
            widths,
        )
        return stop, above
    append(lab, used, time, v, tq, dtp, since, s0.last_dir, s0.gear, q, -1)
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
                append(lab, used, time, v, tq, dtp, since, s0.last_dir, g, 0, -1)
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
        lab = room(lab, used, 3 * widths[q])
        front = wide(front, count, 3 * widths[q])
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
                            append(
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
                        above |= st.speed > ceiling[q + 1] + SLACK
                        used, _ = offer(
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
                            least_rest(seg, start, ceiling, rest, q + 1, st.speed, steps),
                            limit,
                            beam,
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
                shared, ends = shift_run(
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
                        _, ends = shift_run(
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
                            append(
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
                        above |= st.speed > ceiling[q + 1] + SLACK
                        used, _ = offer(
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
                            least_rest(seg, start, ceiling, rest, ends.point, ends.speed, steps),
                            limit,
                            beam,
                        )
            count[r, g] = 0
    return plan_of(lab, best, best_time, s0, start, n, closed, used, widths), above


@njit(cache=True, nogil=True)
def _bounded(
    p, tab, curvature, seg, back, closed, start, s0, rules, end_gear, any_gear, ceiling, rest
):
    """:func:`_programme`, exact, with a bound: a quick run that keeps the :data:`BEAM`
    earliest states of a front finds a pass, and the exact run keeps no state that cannot
    beat it (on the speed ``ceiling`` of passes from ``start`` no faster than ``s0`` and
    the ``rest`` of its time: :mod:`lapsim.simulate.gear_bound`); where a state beats the
    ceiling, or the bounded run finds nothing, the exact run again without the bound.
    Returns a :class:`Plan`."""
    at = (p, tab, curvature, seg, back, closed, start, s0, rules, end_gear, any_gear)
    quick, _ = _programme(*at, np.inf, BEAM, ceiling, rest)
    if quick.time < np.inf:  # the exact run, bounded by the quick run's pass
        plan, above = _programme(*at, quick.time + SLACK, 0, ceiling, rest)
        if not above and plan.time < np.inf:
            return plan
    return _programme(*at, np.inf, 0, ceiling, rest)[0]  # the exact run without the bound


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
def _in_gear(p, tab, curvature, seg, back, start, s0, rules, ceiling, rest):
    """The least-time flying lap that starts at ``start`` in state ``s0`` and arrives there
    in the same gear, repeated from the state it arrives in until that repeats (every
    pass's speed under ``ceiling``, see :func:`_bounded`). Returns ``(plan, rounds,
    periodic)``."""
    plan = _bounded(
        p, tab, curvature, seg, back, True, start, s0, rules, s0.gear, False, ceiling, rest
    )
    rounds = 1
    while rounds < MAX_ROUNDS and plan.time < np.inf:
        if _repeats(s0, plan.end) and _keeps(plan, rules, True):
            return plan, rounds, True
        s0 = plan.end
        plan = _bounded(
            p, tab, curvature, seg, back, True, start, s0, rules, s0.gear, False, ceiling, rest
        )
        rounds += 1
    return plan, rounds, False


@njit(cache=True, nogil=True)
def flying_lap_plan(p, tab, curvature, seg, back, closed, rules):
    """The least-time schedule (0 = first) of a pass on the braking profile ``back`` with
    the driver's ``rules``: an open course from standstill; a closed lap from its slowest
    point, as the kernel starts it, arriving there as it began (periodic). Returns ``(plan,
    rounds, periodic)``."""
    n = curvature.shape[0]
    if not closed:
        s0 = start_state(p, tab, 0.0)
        ceiling = speed_ceiling(p, tab, curvature, seg, back, 0, s0.speed, n - 1)
        rest = rest_times(seg, 0, ceiling, n - 1)
        plan = _bounded(p, tab, curvature, seg, back, False, 0, s0, rules, -1, False, ceiling, rest)
        return plan, 1, True
    start = int(np.argmin(back))
    # every round starts here no faster than the braking profile: one ceiling for them all
    ceiling = speed_ceiling(p, tab, curvature, seg, back, start, back[start], n)
    rest = rest_times(seg, start, ceiling, n)
    before = start - 1 if start > 0 else n - 1
    # the car arrives at the slowest point braking on the profile: no torque, the profile's
    # last step (the next rounds start from the state the lap arrives in)
    dt_in = 2.0 * seg[before] / (back[before] + back[start])
    v = back[start]
    s0 = DriveState(v, 0, 0.0, 0.0, 0, 0.0, 1e9, 0, dt_in)
    # every gear at once, and the lap may end in any: no periodic lap is faster than this one,
    # and if it ends in the gear it began in, arriving as it began, it is periodic itself
    free = _bounded(p, tab, curvature, seg, back, True, start, s0, rules, -1, True, ceiling, rest)
    if free.time == np.inf or (_repeats(free.begin, free.end) and _keeps(free, rules, True)):
        return free, 1, free.time < np.inf
    # else: the lap bound to arrive in the gear it began in, for both of those gears
    best, rounds, periodic = _in_gear(
        p, tab, curvature, seg, back, start, free.begin, rules, ceiling, rest
    )
    rounds += 1
    if free.end.gear != free.begin.gear:
        s1 = DriveState(v, free.end.gear, 0.0, 0.0, 0, 0.0, 1e9, 0, dt_in)
        plan, more, ok = _in_gear(p, tab, curvature, seg, back, start, s1, rules, ceiling, rest)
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
