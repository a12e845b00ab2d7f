"""A lower bound on the time the rest of a pass takes, whatever the gears: what lets the
least-time gear schedule (:mod:`lapsim.simulate.gears`) drop a state that cannot win.

The relaxed car: at each step it is in whichever gear reaches the highest speed, with its
full-load torque delivered (no throttle or boost lag) and no shift to wait for, or it
coasts if that is faster; the speed capped by the braking profile as every step is. Each
step is the kernel's own :func:`lapsim.simulate.driving.drive_step`. From the pass's first
speed this gives :func:`speed_ceiling`, a speed no state of the programme exceeds at a
point: a real step ends below the relaxed step from the same speed (its torque is at most
the full-load torque, :func:`lapsim.simulate.driving.drive_step` builds no more, and a
shift drives part of the step or none), and the relaxed step from a slower car ends no
faster. That last is the monotonicity in speed on which the programme's comparison of
states rests too (``docs/methods/shift-points.md``), and it fails near the cornering
limit, where a slower car has more traction left to drive with (Monza with the STI: a
state 1 % below the ceiling ended a step 0.008 m/s above it); so the relaxed step is also
taken from speeds down to :data:`SAMPLED` below the ceiling, and the fastest counts. A
segment driven from ``v`` to ``v'`` takes ``2 ds / (v + v')``, so the rest of a pass from a
state at a point takes at least its next segment at the ceiling's next speed and every
later one at the ceiling (:func:`least_rest`). The programme checks the ceiling on every
state it keeps (``above``): where a state exceeds it after all, the bound is not used and
the programme runs again without it.

Compiled with numba; ``p``, ``tab`` are the car's numbers and flat table.
"""

from __future__ import annotations

import numpy as np

from lapsim._jit import njit
from lapsim.simulate.driving import drive_step
from lapsim.simulate.gear_states import full_torque

#: A shift time no pass's step outlasts: the relaxed step that coasts the whole segment. [s]
_COASTING = 1e9
#: Slack on the bound and the ceiling, far above the rounding of the sums: a state within
#: it of a known pass, or a speed within it of the ceiling, counts as inside. [s], [m s^-1]
SLACK = 1e-9
#: The relaxed step is taken from the ceiling and from speeds down to this share below it,
#: :data:`_SAMPLES` of them, each twice as far below as the one before (the step is not
#: monotone in speed near the cornering limit, most so just below it). [-]
SAMPLED = 0.25
_SAMPLES = 10


@njit(cache=True, nogil=True)
def speed_ceiling(p, tab, curvature, seg, back, start, speed, steps):
    """The relaxed car's speeds at the points of a pass of ``steps`` steps from point
    ``start`` at ``speed`` (index 0 the pass's first point; ``steps + 1`` of them)."""
    n = curvature.shape[0]
    ceiling = np.empty(steps + 1)
    ceiling[0] = speed
    for q in range(steps):
        i = (start + q) % n
        j = (i + 1) % n
        fastest = _relaxed_step(p, tab, ceiling[q], curvature[i], seg[i], back[j])
        below = SAMPLED
        for _ in range(_SAMPLES):
            v = ceiling[q] * (1.0 - below)
            fastest = max(fastest, _relaxed_step(p, tab, v, curvature[i], seg[i], back[j]))
            below *= 0.5
        ceiling[q + 1] = min(fastest, back[j])
    return ceiling


@njit(cache=True, nogil=True)
def _relaxed_step(p, tab, v, kappa, ds, v_back_next):
    """The relaxed car's speed after a segment from ``v``: the fastest of a coast and every
    gear with its full-load torque. [m s^-1]"""
    fastest = drive_step(p, tab, v, 0.0, 0.1, kappa, ds, v_back_next, 0, _COASTING, 1.0, 0.0).speed
    for g in range(p.layout.n_gears):
        full = full_torque(p, tab, v, g)
        st = drive_step(p, tab, v, full, 0.1, kappa, ds, v_back_next, g, 0.0, 1.0, 0.0)
        fastest = max(fastest, st.speed)
    return fastest


@njit(cache=True, nogil=True)
def rest_times(seg, start, ceiling, steps):
    """The relaxed car's time from each point of the pass to its end (``steps + 1``). [s]"""
    n = seg.shape[0]
    rest = np.zeros(steps + 1)
    for q in range(steps - 1, -1, -1):
        rest[q] = rest[q + 1] + 2.0 * seg[(start + q) % n] / (ceiling[q] + ceiling[q + 1])
    return rest


@njit(cache=True, nogil=True)
def least_rest(seg, start, ceiling, rest, q, speed, steps):
    """A lower bound on the time the rest of the pass takes from a state at ``speed`` at
    its point ``q`` (less :data:`SLACK`). [s]"""
    if q >= steps:
        return 0.0
    ds = seg[(start + q) % seg.shape[0]]
    return 2.0 * ds / (speed + ceiling[q + 1]) + rest[q + 1] - SLACK
