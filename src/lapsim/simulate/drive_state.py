"""The records of the driving pass (:mod:`lapsim.simulate.driving`): the powertrain state it
carries from step to step, the trace it writes per point and the log of states that a flying
lap's repeat pass compares itself with, and how each is advanced, written and compared.

Compiled ``nogil`` with numba. The helpers that only read and write arrays they are given run
without numba's reference counting (``_nrt=False``): the arrays are their caller's, and each
record is read and written by index from the live array.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.gear_rules import GEAR_HOLD_TIME
from lapsim.vehicle.powertrain import engine_speed_from_road_speed
from lapsim.vehicle.table import gear_ratio

#: One point of a driving pass's trace (:func:`new_trace`).
TRACE_DTYPE = np.dtype(
    [
        ("speed", np.float64),  # at the point [m s^-1]
        ("gear", np.int64),  # engaged, or the target of a shift in progress (0 = first)
        ("engine_speed", np.float64),  # [rad s^-1]
        ("throttle", np.float64),  # [-]
        ("brake", np.float64),  # [-]
        ("limit", np.int64),  # a Limit
        ("shift_dir", np.int64),  # +1 up, -1 down, 0 not shifting
        ("shift_elapsed", np.float64),  # time since the shift in progress began [s]
        ("torque", np.float64),  # engine torque the step uses [N m]
        ("dt", np.float64),  # time to drive the segment to the next point [s]
    ]
)

#: The powertrain state at the start of a step, kept per point by a pass for a flying lap's
#: repeat pass to stop where it meets it (:func:`forward_lap`).
STATE_DTYPE = np.dtype(
    [
        ("speed", np.float64),
        ("gear", np.int64),
        ("torque", np.float64),
        ("shift_remaining", np.float64),
        ("shift_dir", np.int64),
        ("since_shift", np.float64),  # clipped at GEAR_HOLD_TIME
        ("last_dir", np.int64),
        ("dt_prev", np.float64),
    ]
)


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


@njit(cache=True, nogil=True)
def new_trace(n):
    """A trace of ``n`` points (:data:`TRACE_DTYPE`), zeros."""
    return np.zeros(n, dtype=TRACE_DTYPE)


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


@njit(cache=True, nogil=True, _nrt=False)
def record_step(trace, i, s, st, shifting):
    """Write the step ``st`` from state ``s`` at point ``i`` into ``trace``."""
    row = trace[i]
    row.speed = s.speed
    row.gear = s.gear
    row.engine_speed = st.engine_speed
    row.throttle = st.throttle
    row.brake = st.brake
    row.limit = st.limit
    row.shift_dir = s.shift_dir if shifting else 0
    row.shift_elapsed = s.shift_elapsed if shifting else 0.0
    row.torque = st.torque_used
    row.dt = st.dt


@njit(cache=True, nogil=True, _nrt=False)
def finish_open(p, tab, trace, state):
    """The last point of an open course's trace: its speed, the rest as the last step's."""
    last = trace.shape[0] - 1
    row, prev = trace[last], trace[last - 1]
    row.speed = state.speed
    row.gear = prev.gear
    row.engine_speed = engine_speed_from_road_speed(
        state.speed, gear_ratio(p, tab, prev.gear), p.wheel_radius
    )
    row.throttle = prev.throttle
    row.brake = prev.brake
    row.limit = prev.limit
    row.torque = prev.torque


@njit(cache=True, nogil=True)
def shift_memory(s):
    """What the state remembers of the last shift for the gear rules: ``(time since it began,
    clipped at the hold time; its direction, 0 once the hold time has passed)``: states that
    agree in it allow the same shifts (:func:`lapsim.simulate.gear_rules.may_shift`)."""
    if s.since_shift >= GEAR_HOLD_TIME:
        return GEAR_HOLD_TIME, 0
    return s.since_shift, s.last_dir


@njit(cache=True, nogil=True, _nrt=False)
def log_state(log, i, s):
    since, last_dir = shift_memory(s)
    row = log[i]
    row.speed = s.speed
    row.gear = s.gear
    row.torque = s.torque
    row.shift_remaining = s.shift_remaining
    row.shift_dir = s.shift_dir
    row.since_shift = since
    row.last_dir = last_dir
    row.dt_prev = s.dt_prev


@njit(cache=True, nogil=True, _nrt=False)
def same_as_logged(log, i, s):
    since, last_dir = shift_memory(s)
    row = log[i]
    return (
        abs(row.speed - s.speed) <= 1e-12 * max(s.speed, 1.0)
        and row.gear == s.gear
        and abs(row.torque - s.torque) <= 1e-9 * max(abs(s.torque), 1.0)
        and abs(max(row.shift_remaining, 0.0) - max(s.shift_remaining, 0.0)) <= 1e-12
        and row.shift_dir == s.shift_dir
        and abs(row.since_shift - since) <= 1e-12
        and row.last_dir == last_dir
        and abs(row.dt_prev - s.dt_prev) <= 1e-12 * s.dt_prev
    )


@njit(cache=True, nogil=True)
def same_state(a, b):
    """Whether two powertrain states at the start line lead to the same lap."""
    if abs(a.speed - b.speed) > 1e-9 * max(a.speed, 1.0):
        return False
    since_a, dir_a = shift_memory(a)
    since_b, dir_b = shift_memory(b)
    if a.gear != b.gear or a.shift_dir != b.shift_dir or dir_a != dir_b:
        return False
    if abs(a.torque - b.torque) > 1e-6 * max(abs(a.torque), 1.0):
        return False
    if abs(max(a.shift_remaining, 0.0) - max(b.shift_remaining, 0.0)) > 1e-9:
        return False
    return abs(since_a - since_b) <= 1e-9
