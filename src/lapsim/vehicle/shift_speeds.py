"""Between which road speeds one gear gives more drive force than the next: the bounds of the
driver model's force comparisons (:func:`lapsim.simulate.driving.gear_wanted`), found once per
car by :func:`lapsim.vehicle.params.pack_vehicle` (a module of its own, compiled, so that the
formulas of :mod:`lapsim.vehicle.powertrain` load without numba)."""

from __future__ import annotations

import numpy as np

from lapsim._jit import njit
from lapsim.vehicle.powertrain import gear_force
from lapsim.vehicle.table import gear_ratio


@njit(cache=True, nogil=True)
def _pieces(p, tab, gear, other):
    """The road speeds at which the full-load drive force of ``gear`` or of ``other`` (0 =
    first) has a breakpoint: every point of the torque curve, idle, the rev limit and the
    launch speed through either gear, and 0 and the top speed; sorted. [m s^-1]"""
    lay = p.layout
    n = lay.n_curve
    out = np.empty(2 * (n + 3) + 2)
    k = 0
    for g in (gear, other):
        to_road = p.wheel_radius / gear_ratio(p, tab, g)
        for i in range(n):
            out[k] = tab[lay.curve_speed + i] * to_road
            k += 1
        out[k] = p.idle * to_road
        out[k + 1] = p.rev_limit * to_road
        out[k + 2] = p.launch * to_road
        k += 3
    out[k] = 0.0
    out[k + 1] = p.speed_cap
    return np.unique(np.minimum(np.maximum(out, 0.0), p.speed_cap))


@njit(cache=True, nogil=True)
def _more_force(p, tab, gear, other, first):
    """The least (``first``) or the most road speed at which ``other`` gives more full-load
    drive force than ``gear``; inf (-inf) if none. Both forces are linear in the road speed
    between the breakpoints of :func:`_pieces`, so their difference is too: it is checked at
    each breakpoint and just inside both ends of each piece, and the answer is the end of the
    first (last) piece where it is positive anywhere: a bound, never past the true speed."""
    speeds = _pieces(p, tab, gear, other)
    found = np.inf if first else -np.inf
    for i in range(speeds.shape[0]):
        a = speeds[i]
        here = gear_force(p, tab, a, other) > gear_force(p, tab, a, gear)
        inside = False
        if i + 1 < speeds.shape[0]:
            b = speeds[i + 1]
            d = 1e-9 * (b - a)
            for v in (a + d, b - d):
                if gear_force(p, tab, v, other) > gear_force(p, tab, v, gear):
                    inside = True
        if first:
            if here or inside:
                return a
        else:
            if here:
                found = a
            if inside:
                found = speeds[i + 1]
    return found


@njit(cache=True, nogil=True)
def force_crossings(p, tab):
    """For every gear, the least road speed at which the next gear up gives more full-load
    drive force (inf in top gear), and the most road speed at which the next gear down does
    (-inf in first): the driver model evaluates the forces only between them
    (:func:`lapsim.simulate.driving.gear_wanted`). ``(up_from, down_below)``. [m s^-1]"""
    n = p.layout.n_gears
    up = np.full(n, np.inf)
    down = np.full(n, -np.inf)
    for g in range(n):
        if g + 1 < n:
            up[g] = _more_force(p, tab, g, g + 1, True)
        if g > 0:
            down[g] = _more_force(p, tab, g, g - 1, False)
    return up, down
