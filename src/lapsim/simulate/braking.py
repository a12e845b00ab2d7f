"""The braking pass of the lap simulation: the fastest speed at each point from which the car
can still brake down to every later speed bound."""

from __future__ import annotations

import math

import numpy as np

from lapsim._jit import njit
from lapsim.vehicle.envelope import bound_at, brake_force_in, envelope_cell, resistance_in


@njit(cache=True, nogil=True, inline="always")
def braking_reach(p, tab, speed, curvature, ds):
    """Highest speed at the start of a segment of length ``ds`` from which braking at the
    limit (brake force and resistance, both at ``speed``, from the car's limit envelope) ends
    it at ``speed``. [m s^-1]"""
    cell = envelope_cell(p, tab, speed, speed * speed * abs(curvature))
    decel = (brake_force_in(p, tab, cell) + resistance_in(p, tab, speed, cell)) / p.mass
    return math.sqrt(speed * speed + 2.0 * decel * ds)


@njit(cache=True, nogil=True, _nrt=False)
def _fill_bound(p, tab, curvature, out):
    for i in range(curvature.shape[0]):
        out[i] = bound_at(p, tab, abs(curvature[i]))


@njit(cache=True, nogil=True)
def speed_bound(p, tab, curvature):
    """Vehicle-dynamics speed bound at every point of a path, capped at the top speed
    (:func:`lapsim.vehicle.envelope.bound_at`). [m s^-1]"""
    out = np.empty(curvature.shape[0])
    _fill_bound(p, tab, curvature, out)
    return out


@njit(cache=True, nogil=True, _nrt=False)
def _brake_back(p, tab, curvature, seg, out, start):
    n = out.shape[0]
    j = start
    for _ in range(n - 1):
        i = j - 1 if j > 0 else n - 1
        v = out[j]
        if out[i] > v:
            reach = braking_reach(p, tab, v, curvature[i], seg[i])
            if reach < out[i]:
                out[i] = reach
        j = i


@njit(cache=True, nogil=True)
def backward_pass(p, tab, curvature, seg, bound, closed):
    """Fastest speed at each point from which every later bound can still be met. [m s^-1]

    From the slowest point (a closed lap) or the end (an open course) backwards; segment i is
    braked on the curvature of point i, as the driving pass drives it. Where the bound is no
    higher than the speed after the segment, the bound holds (braking only adds speed).
    """
    n = bound.shape[0]
    out = bound.copy()
    start = int(np.argmin(bound)) if closed else n - 1
    _brake_back(p, tab, curvature, seg, out, start)
    return out
