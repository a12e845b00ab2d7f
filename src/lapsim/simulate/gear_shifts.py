"""A shift as the lap kernel drives it, for the least-time gear schedule
(:mod:`lapsim.simulate.gears`): from the state in which it begins to the state in which it
ends, each step the kernel's :func:`lapsim.simulate.driving.drive_step`, as
:func:`lapsim.simulate.driving.forward_lap` takes it on a schedule. Compiled with numba.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.driving import drive_step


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
def shift_run(p, tab, curvature, seg, back, start, steps, s, target, shared_only, fresh):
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
