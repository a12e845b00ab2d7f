"""The drivable lap: the fastest lap a human with :class:`DriverLimits` can drive.

The lap simulation's own driver is perfect (:mod:`lapsim.simulate.driving`). This pass drives
the same car with a human's limits:

- **Steering.** The road-wheel angle ``atan(L kappa)`` changes at most ``steering_rate``: a
  speed cap ``v <= rate ds / |d delta|`` on each segment's two points (:func:`steering_cap`),
  met by the braking pass as any speed bound.
- **Shifts.** A gear change begins at least ``shift_interval`` after the previous one.
- **Pedals.** The throttle rises at most ``throttle_apply_rate`` and the brake falls at most
  ``brake_release_rate`` (shares of full travel per second); after one pedal the other is used
  only ``pedal_change_time`` after the first was last pressed. Both are met step by step: the
  throttle is capped, the brake held on (the car slows below the braking profile, never above).
- **Brake points.** Going from the throttle to the brake takes time: the throttle released at
  its rate, the pedal change, the brake applied at its rate. Before each step the pass looks
  ahead: if that manoeuvre begun one step later would leave the car above the braking profile
  before the brake has caught up with it, it begins now.

During a gear change the throttle's rates are not checked (the shift time is the driver's lift
and re-apply), and the throttle after it may rise from its level before the shift. What is
left out: a throttle lift to part throttle at a corner taken without braking still follows the
perfect driver (it can ask for a faster release than ``throttle_release_rate``), and so does
a brake pressed harder in the middle of a braking zone; :func:`lapsim.simulate.drivability.demands`
reports whatever a drivable lap still asks for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.braking import backward_pass, speed_bound
from lapsim.simulate.codes import Status
from lapsim.simulate.drive_state import advance, finish_open, new_trace, record_step, same_state
from lapsim.simulate.driving import (
    begin_shift,
    braking_ahead,
    choose_gear,
    drive_step,
    first_state,
)
from lapsim.simulate.kernel import MAX_FLYING_PASSES, KernelLap
from lapsim.vehicle.envelope import brake_force_in, envelope_cell, resistance_in

if TYPE_CHECKING:
    from lapsim.simulate.drivability import DriverLimits

# the phases of the pass: driving as it likes, or on the way from the throttle to the brake
_FREE, _RELEASE, _WAIT, _RAMP = range(4)


class DriverParams(NamedTuple):
    """A driver's limits as the compiled pass reads them (:func:`pack_limits`), SI."""

    steering_rate: float  # road-wheel angle rate [rad s^-1]
    throttle_apply_rate: float  # [1/s]
    throttle_release_rate: float  # [1/s]
    brake_apply_rate: float  # [1/s]
    brake_release_rate: float  # [1/s]
    pedal_change_time: float  # [s]
    shift_interval: float  # [s]


class Pedals(NamedTuple):
    """The pedals between steps of a drivable pass."""

    throttle: float  # [-]
    brake: float  # [-]
    since_on: float  # time since a pedal was last pressed [s]
    last_on: float  # which: +1 the throttle, -1 the brake, 0 none
    phase: int  # _FREE, _RELEASE, _WAIT or _RAMP


#: Most steps a look-ahead drives before it gives up (then the manoeuvre is begun). [-]
_PLAN_STEPS = 2000
#: The brake's lead (:func:`brake_lead`) assumes this share of the apply rate, for the steps'
#: times that differ from the profile's. [-]
_LEAD_RATE_SHARE = 0.9
#: A look-ahead drives this much longer than the pedals take to go from full throttle to
#: full brake. [s]
_PLAN_MARGIN = 0.1


def pack_limits(limits: DriverLimits) -> DriverParams:
    """The kernel's record of a driver's limits."""
    return DriverParams(
        steering_rate=float(limits.steering_rate),
        throttle_apply_rate=float(limits.throttle_apply_rate),
        throttle_release_rate=float(limits.throttle_release_rate),
        brake_apply_rate=float(limits.brake_apply_rate),
        brake_release_rate=float(limits.brake_release_rate),
        pedal_change_time=float(limits.pedal_change_time),
        shift_interval=float(limits.shift_interval),
    )


def steering_cap(
    curvature: np.ndarray, seg: np.ndarray, wheelbase: float, rate: float, closed: bool
) -> np.ndarray:
    """The highest speed at each point at which the kinematic road-wheel angle changes no
    faster than ``rate`` [rad/s] over the segments on either side. [m s^-1]"""
    delta = np.arctan(wheelbase * np.asarray(curvature, dtype=float))
    n = delta.shape[0]
    nxt = np.roll(delta, -1) if closed else np.append(delta[1:], delta[-1])
    change = np.abs(nxt - delta)
    per_segment = np.full(n, np.inf)
    np.divide(rate * np.asarray(seg, dtype=float), change, out=per_segment, where=change > 0.0)
    if not closed:
        per_segment[n - 1] = np.inf
    # the segment's average speed sets its rate: cap both of its points
    before = np.roll(per_segment, 1) if closed else np.concatenate([[np.inf], per_segment[:-1]])
    return np.ascontiguousarray(np.minimum(per_segment, before))


@njit(cache=True, nogil=True)
def _step(p, tab, s, kappa, ds, v_back_next, throttle_cap, brake_min):
    shifting = s.shift_remaining > 0.0
    return drive_step(
        p,
        tab,
        s.speed,
        s.torque,
        s.dt_prev,
        kappa,
        ds,
        v_back_next,
        s.gear,
        s.shift_remaining if shifting else 0.0,
        throttle_cap,
        brake_min,
    )


@njit(cache=True, nogil=True)
def _full_brake(p, tab, speed, kappa):
    """The share of the brake pedal that gives the most brake force the tyres allow. [-]"""
    cell = envelope_cell(p, tab, speed, speed * speed * abs(kappa))
    return min(brake_force_in(p, tab, cell) / p.brake_force, 1.0)


@njit(cache=True, nogil=True)
def _profile_brake(p, tab, curvature, seg, back, i, j):
    """The brake pedal share that follows the braking profile from point ``i`` to ``j`` (0
    where the profile does not fall). [-]"""
    v0, v1 = back[i], back[j]
    if v1 >= v0 or seg[i] <= 0.0:
        return 0.0
    res = resistance_in(p, tab, v0, envelope_cell(p, tab, v0, v0 * v0 * abs(curvature[i])))
    force = p.mass * (v0 * v0 - v1 * v1) / (2.0 * seg[i]) - res
    return min(max(force / p.brake_force, 0.0), 1.0)


@njit(cache=True, nogil=True)
def brake_lead(p, tab, curvature, seg, back, closed, rate):
    """The least brake at each point from which a driver who applies it at most at ``rate``
    [1/s] can still give every later brake that the braking profile asks (0 where nothing
    later asks for more than the rate allows). [-]"""
    n = curvature.shape[0]
    ahead = np.zeros(n)
    if n < 2:
        return ahead
    rounds = 2 if closed else 1
    j = 0 if closed else n - 1
    later = 0.0  # the least brake at point j for the profile from j on
    for _ in range(rounds * n - (0 if closed else 1)):
        i = j - 1 if j > 0 else n - 1
        dt = 2.0 * seg[i] / (back[i] + back[j]) if back[i] + back[j] > 0.0 else 0.0
        ahead[i] = max(later - _LEAD_RATE_SHARE * rate * dt, 0.0)
        need = _profile_brake(p, tab, curvature, seg, back, i, j)
        later = max(need, ahead[i])
        j = i
    return ahead


@njit(cache=True, nogil=True)
def _ramp_step(p, tab, curvature, seg, back, lead, i, j, s, ramp, floor):
    """A step with the brake going on at most to ``ramp``: as much as the braking profile
    asks here, at least what it asks later (``lead``, :func:`brake_lead`) as far as the ramp
    allows, and at least ``floor`` (the brake's release rate). Returns the step and whether
    the profile asks more than ``ramp`` (the brake came too late)."""
    free = _step(p, tab, s, curvature[i], seg[i], back[j], 0.0, 0.0)
    if free.brake > ramp * (1.0 + 1e-9):
        return free, True
    late = free.brake > 0.0 and lead[i] > ramp * (1.0 + 1e-9)
    target = max(min(ramp, lead[i]), floor)
    if free.brake >= target:
        return free, late
    return _step(p, tab, s, curvature[i], seg[i], back[j], 0.0, target), late


@njit(cache=True, nogil=True)
def _next_phase(phase, throttle, since_on, last_on, lim):
    """The phase of the way to the brake at a step whose throttle is ``throttle``: released
    already, then the brake once the pedal change time after the throttle has passed."""
    if phase == _RELEASE and throttle <= 0.0:
        phase = _WAIT  # off already at this point
    if phase == _WAIT and (last_on <= 0.0 or since_on >= lim.pedal_change_time):
        phase = _RAMP
    return phase


@njit(cache=True, nogil=True)
def _too_late(
    p, tab, curvature, seg, back, lead, closed, i, s, phase, theta, brake, since_on, last_on, lim
):
    """Whether the way to the brake begun at point ``i`` in ``phase`` (state ``s``, throttle
    ``theta`` and brake ``brake`` before the step, ``since_on`` seconds after a pedal was last
    pressed, the throttle if ``last_on`` > 0) leaves the car needing more brake than the
    driver can have applied."""
    n = curvature.shape[0]
    # long enough to release the throttle, change pedals and apply the brake fully, from
    # wherever they are: past it, the pass's own look-ahead takes over
    horizon = (
        theta / lim.throttle_release_rate
        + lim.pedal_change_time
        + 1.0 / lim.brake_apply_rate
        + _PLAN_MARGIN
    )
    elapsed = 0.0
    for _ in range(_PLAN_STEPS):
        if (not closed and i == n - 1) or elapsed >= horizon:
            return False
        j = i + 1 if i + 1 < n else 0
        if phase == _RELEASE:
            theta = max(theta - lim.throttle_release_rate * s.dt_prev, 0.0)
        phase = _next_phase(phase, theta, since_on, last_on, lim)
        if phase == _RELEASE:
            st = _step(p, tab, s, curvature[i], seg[i], back[j], theta, 0.0)
            if st.brake > 0.0:
                return True
            if st.throttle > 0.0:
                since_on, last_on = st.dt, 1.0
            else:
                since_on += st.dt
        elif phase == _WAIT:
            st = _step(p, tab, s, curvature[i], seg[i], back[j], 0.0, 0.0)
            if st.brake > 0.0:
                return True
            since_on += st.dt
        else:
            ramp = brake + lim.brake_apply_rate * s.dt_prev
            floor = max(brake - lim.brake_release_rate * s.dt_prev, 0.0)
            st, late = _ramp_step(p, tab, curvature, seg, back, lead, i, j, s, ramp, floor)
            if late:
                return True
            if ramp >= 1.0:
                return False  # the pedal is down: whatever the profile asks, it can give
            brake = st.brake
        if s.speed + st.speed <= 1e-9:
            return False
        elapsed += st.dt
        s = advance(s, st, s.shift_remaining > 0.0)
        i = j
    return True


@njit(cache=True, nogil=True)
def _release_too_soon(p, tab, curvature, seg, back, lead, closed, j, s, st, shifting, lim):
    """Whether easing the brake as the step ``st`` from ``s`` does leaves it to go on again
    later faster than the driver can apply it."""
    if shifting:
        return False
    return _too_late(
        p,
        tab,
        curvature,
        seg,
        back,
        lead,
        closed,
        j,
        advance(s, st, shifting),
        _RAMP,
        0.0,
        st.brake,
        0.0,
        -1.0,
        lim,
    )


@njit(cache=True, nogil=True)
def _pass(p, tab, curvature, seg, back, lead, closed, start, s, pedals, trace, lim, schedule):
    """One drivable pass from ``start`` in state ``s`` with the pedal state ``pedals``
    (throttle, brake, time since a pedal was last pressed, which one: +1 throttle, -1 brake,
    and the phase); fills ``trace``. Returns ``(state, pedals, status)`` at the end."""
    n = curvature.shape[0]
    steps = n if closed else n - 1
    theta, brake, since_on, last_on, phase = pedals
    status = Status.OK
    i = start
    for _ in range(steps):
        j = i + 1 if i + 1 < n else 0
        if s.shift_remaining <= 0.0:
            if s.since_shift < lim.shift_interval:
                s = begin_shift(p, s, s.gear)  # too soon after the last shift: hold
            elif schedule.shape[0] > 0:
                s = begin_shift(p, s, schedule[i])
            else:
                s = choose_gear(p, tab, s, back, seg, j, closed)
        shifting = s.shift_remaining > 0.0
        dtp = s.dt_prev
        brake_floor = max(brake - lim.brake_release_rate * dtp, 0.0)
        throttle_cap = min(theta + lim.throttle_apply_rate * dtp, 1.0)
        if last_on < 0.0 and since_on < lim.pedal_change_time:
            throttle_cap = 0.0
        if phase == _FREE:
            st = _step(p, tab, s, curvature[i], seg[i], back[j], throttle_cap, 0.0)
            if st.brake > 0.0 and lead[i] > max(st.brake, brake_floor):
                # braking on the profile: no less than what the brake needs later on
                hold = min(lead[i], brake + lim.brake_apply_rate * dtp)
                st = _step(p, tab, s, curvature[i], seg[i], back[j], 0.0, max(hold, brake_floor))
            elif brake_floor > st.brake:
                st = _step(p, tab, s, curvature[i], seg[i], back[j], throttle_cap, brake_floor)
            if st.brake > brake:
                phase = _RAMP  # the brake goes on (again): at its rate, from where it is
            elif brake > 0.0:
                if _release_too_soon(
                    p, tab, curvature, seg, back, lead, closed, j, s, st, shifting, lim
                ):
                    phase = _RAMP  # eased too far, the brake could not come back in time
            elif st.brake <= 0.0 and not (not closed and j == n - 1):
                # would the way to the brake begun after this step be too late?
                horizon = st.speed * (
                    theta / lim.throttle_release_rate
                    + lim.pedal_change_time
                    + 1.0 / lim.brake_apply_rate
                    + 4.0 * dtp
                )
                if braking_ahead(back, seg, j, st.speed, horizon + 2.0 * seg[i], closed):
                    s_next = advance(s, st, shifting)
                    on_next = st.dt if st.throttle > 0.0 else since_on + st.dt
                    th_next = theta if shifting else st.throttle
                    if _too_late(
                        p,
                        tab,
                        curvature,
                        seg,
                        back,
                        lead,
                        closed,
                        j,
                        s_next,
                        _RELEASE,
                        th_next,
                        0.0,
                        on_next,
                        1.0 if st.throttle > 0.0 else last_on,
                        lim,
                    ):
                        phase = _RELEASE
        cap = 0.0
        if phase == _RELEASE:
            cap = 0.0 if shifting else max(theta - lim.throttle_release_rate * dtp, 0.0)
        phase = _next_phase(phase, cap, since_on, last_on, lim)
        if phase == _RELEASE:
            st = _step(p, tab, s, curvature[i], seg[i], back[j], cap, 0.0)
        elif phase in (_WAIT, _RAMP):
            if phase == _WAIT:
                st = _step(p, tab, s, curvature[i], seg[i], back[j], 0.0, 0.0)
            else:
                ramp = brake + lim.brake_apply_rate * dtp
                st, _late = _ramp_step(
                    p, tab, curvature, seg, back, lead, i, j, s, ramp, brake_floor
                )
                if st.brake < brake and _release_too_soon(
                    p, tab, curvature, seg, back, lead, closed, j, s, st, shifting, lim
                ):
                    st = _step(p, tab, s, curvature[i], seg[i], back[j], 0.0, brake)
                if st.brake <= 0.0 or ramp >= _full_brake(p, tab, s.speed, curvature[i]):
                    phase = _FREE  # the brake is off again, or can give all it takes
        if s.speed + st.speed <= 1e-9:
            status = Status.STALLED
        record_step(trace, i, s, st, shifting)
        if status != Status.OK:
            break
        # the pedals after the step (the throttle keeps its level through a shift)
        if not shifting:
            theta = st.throttle
        brake = st.brake
        if st.throttle > 0.0 or st.brake > 0.0:
            last_on = 1.0 if st.throttle > 0.0 else -1.0
            since_on = st.dt
        else:
            since_on += st.dt
        s = advance(s, st, shifting)
        i = j
    return s, Pedals(theta, brake, min(since_on, 1e9), last_on, phase), status


@njit(cache=True, nogil=True)
def simulate_drivable(car, curvature, seg, closed, schedule, lim, cap):
    """The lap of :func:`lapsim.simulate.kernel.simulate` with a human driver's limits
    ``lim`` (:func:`pack_limits`) and a speed cap per point (``cap``, [m/s]: the steering
    rate's, :func:`steering_cap`). Returns a :class:`~lapsim.simulate.kernel.KernelLap`."""
    p, tab = car.params, car.table
    n = curvature.shape[0]
    bound = np.minimum(speed_bound(p, tab, curvature), cap)
    back = backward_pass(p, tab, curvature, seg, bound, closed)
    lead = brake_lead(p, tab, curvature, seg, back, closed, lim.brake_apply_rate)
    trace = new_trace(n)
    start, state = first_state(p, tab, curvature, seg, back, closed, schedule)
    pedals = Pedals(0.0, 0.0, 1e9, 0.0, _FREE)
    passes = 0
    status = Status.OK
    for _ in range(MAX_FLYING_PASSES):
        passes += 1
        end, end_pedals, status = _pass(
            p, tab, curvature, seg, back, lead, closed, start, state, pedals, trace, lim, schedule
        )
        if not closed or status != Status.OK:
            state = end
            break
        same = (
            same_state(state, end)
            and abs(end_pedals.throttle - pedals.throttle) <= 1e-9
            and abs(end_pedals.brake - pedals.brake) <= 1e-9
            and end_pedals.phase == pedals.phase
        )
        state, pedals = end, end_pedals
        if same:
            break
        if passes == MAX_FLYING_PASSES:
            status = Status.NOT_PERIODIC
    if not closed:
        finish_open(p, tab, trace, state)
    return KernelLap(bound, back, trace, status, passes)
