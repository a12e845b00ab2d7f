"""The braking pass of the lap simulation: the fastest speed at each point from which the car
can still brake down to every later speed bound."""

from __future__ import annotations

import math

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.limits import brake_capacity, cornering_resistance, speed_grip


@njit(cache=True, nogil=True)
def braking_reach(p, t, speed, curvature, ds):
    """Highest speed at the start of a segment of length ``ds`` from which braking at the
    limit (brake force and resistance, both at ``speed``) ends it at ``speed``. [m s^-1]"""
    gfac = speed_grip(t, speed)
    res = cornering_resistance(p, t, speed, curvature, gfac)
    decel = (brake_capacity(p, speed, curvature, gfac, res) + res) / p.mass
    return math.sqrt(speed * speed + 2.0 * decel * ds)


@njit(cache=True, nogil=True)
def backward_pass(p, t, curvature, seg, bound, closed):
    """Fastest speed at each point from which every later bound can still be met. [m s^-1]

    From the slowest point (a closed lap) or the end (an open course) backwards; segment i is
    braked on the curvature of point i, as the driving pass drives it.
    """
    n = bound.shape[0]
    out = bound.copy()
    start = int(np.argmin(bound)) if closed else n - 1
    j = start
    for _ in range(n - 1):
        i = j - 1 if j > 0 else n - 1
        reach = braking_reach(p, t, out[j], curvature[i], seg[i])
        if reach < out[i]:
            out[i] = reach
        j = i
    return out
