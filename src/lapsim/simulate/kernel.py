"""The compiled lap simulation: speed bound, braking pass, driving pass, flying-lap repeat.

The classic quasi-steady-state method (e.g. OptimumLap, OpenLAP; D. Brayshaw and M. Harrison,
Proc. IMechE D 219, 2005): the vehicle-dynamics speed bound at every point
(:mod:`lapsim.vehicle.envelope`), a braking pass backwards from the slowest point
(:mod:`lapsim.simulate.braking`), then a driving pass with the powertrain state
(:mod:`lapsim.simulate.driving`), repeated on a closed lap until the start state repeats.
The model and its equations: ``docs/methods/lap-simulation.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.braking import backward_pass, speed_bound
from lapsim.simulate.codes import Status
from lapsim.simulate.drive_state import STATE_DTYPE, finish_open, new_trace, same_state
from lapsim.simulate.driving import first_state, forward_lap

#: Driving passes at most for the flying lap's start state to repeat.
MAX_FLYING_PASSES = 12
#: The ``schedule`` of :func:`simulate` that lets the driver choose the gears.
NO_SCHEDULE = np.zeros(0, dtype=np.int64)


class LapColumns(NamedTuple):
    """A driving pass's trace as the lap's columns (contiguous arrays), with the time at each
    point and the longitudinal acceleration (:func:`time_and_accel`)."""

    speed: np.ndarray  # [m s^-1]
    time: np.ndarray  # [s]
    accel_long: np.ndarray  # [m s^-2]
    gear: np.ndarray  # 1 = first
    engine_speed: np.ndarray  # [rad s^-1]
    throttle: np.ndarray  # [-]
    brake: np.ndarray  # [-]
    limit: np.ndarray  # Limit codes
    shift: np.ndarray  # +1 up, -1 down, 0 none
    shift_elapsed: np.ndarray  # [s]
    torque: np.ndarray  # [N m]
    lap_time: float  # the sum of the steps' times [s]


class KernelLap(NamedTuple):
    """What :func:`simulate` returns; every array has the path's length."""

    bound: np.ndarray  # vehicle-dynamics speed bound [m s^-1]
    back: np.ndarray  # braking-pass profile [m s^-1]
    trace: np.ndarray  # the driving pass (TRACE_DTYPE): speed, gear, pedals, ... dt per segment
    status: int  # a Status
    passes: int  # driving passes run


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
def lap_columns(trace, seg, closed):
    """The :class:`LapColumns` of a driving pass's ``trace`` (:data:`TRACE_DTYPE`)."""
    n = trace.shape[0]
    speed = np.empty(n)
    dt = np.empty(n)
    gear = np.empty(n, dtype=np.int64)
    engine_speed = np.empty(n)
    throttle = np.empty(n)
    brake = np.empty(n)
    limit = np.empty(n, dtype=np.int64)
    shift = np.empty(n, dtype=np.int64)
    shift_elapsed = np.empty(n)
    torque = np.empty(n)
    lap_time = 0.0
    for i in range(n):
        row = trace[i]
        speed[i] = row.speed
        dt[i] = row.dt
        lap_time += row.dt
        gear[i] = row.gear + 1
        engine_speed[i] = row.engine_speed
        throttle[i] = row.throttle
        brake[i] = row.brake
        limit[i] = row.limit
        shift[i] = row.shift_dir
        shift_elapsed[i] = row.shift_elapsed
        torque[i] = row.torque
    time, accel = time_and_accel(speed, dt, seg, closed)
    return LapColumns(
        speed,
        time,
        accel,
        gear,
        engine_speed,
        throttle,
        brake,
        limit,
        shift,
        shift_elapsed,
        torque,
        lap_time,
    )


@njit(cache=True, nogil=True)
def simulate(car, curvature, seg, closed, schedule):
    """Run the whole lap simulation of ``car`` (a PackedVehicle) on a sampled path.

    ``curvature`` per point [1/m], ``seg`` the length of the segment from each point to the
    next [m] (an open path's last entry is 0). ``schedule``: the gear to be in at each point
    (0 = first), or an empty int64 array for the driver's own choice
    (:func:`lapsim.simulate.driving.choose_gear`). A closed path is driven as a flying lap (the
    state at the start repeats), an open one from a standing start. Returns a
    :class:`KernelLap`; ``trace.dt[i]`` is the time to drive segment i.
    """
    p, tab = car.params, car.table
    n = curvature.shape[0]
    bound = speed_bound(p, tab, curvature)
    back = backward_pass(p, tab, curvature, seg, bound, closed)
    trace = new_trace(n)
    start, state = first_state(p, tab, curvature, seg, back, closed, schedule)
    passes = 0
    status = Status.OK
    log = np.empty(n, dtype=STATE_DTYPE)  # each row written before a repeat pass reads it
    previous = state
    for _ in range(MAX_FLYING_PASSES):
        passes += 1
        state, status, synced = forward_lap(
            p, tab, curvature, seg, back, closed, start, state, trace, log, passes > 1, schedule
        )
        if not closed or status != Status.OK:
            break
        # flying lap: repeat from the end state until the whole powertrain state repeats
        # (or the repeat pass runs into the previous pass's trajectory)
        if synced or same_state(previous, state):
            break
        if passes == MAX_FLYING_PASSES:
            status = Status.NOT_PERIODIC
            break
        previous = state
    if not closed:
        finish_open(p, tab, trace, state)
    return KernelLap(bound, back, trace, status, passes)
