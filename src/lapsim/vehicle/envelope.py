"""The car's limit envelope, tabulated once per car: the speed bound against curvature, and the
largest brake force, the largest drive force and the cornering resistance against speed and
lateral acceleration.

A lap asks for these limits at every point of the line, several times a lap; each is a root of
the exact quasi-steady model (:mod:`lapsim.vehicle.limits`), solved there to about 1e-11, which
costs a few hundred nanoseconds. GGV-based lap simulators tabulate them once per car; so does
lapsim, at :func:`lapsim.vehicle.params.pack_vehicle`:

* **Speed bound.** ``v(x)`` on a uniform grid in ``x = |kappa|^-1/2`` (for a point mass with
  constant friction ``v = sqrt(mu g) x``, a straight line), from :data:`KAPPA_MAX` to the
  curvature above which the car corners at its top speed, with the slope at every node from
  the implicit function theorem, interpolated by cubic Hermite polynomials. Tighter than
  :data:`KAPPA_MAX` (and for a car with positive load sensitivity, whose cornering margin need
  not fall with the curvature) the bound is solved exactly at each point.
* **Brake force, drive force, resistance.** At the speeds ``k h`` (:data:`ENV_SPEED_STEP`, the
  grid of the tyre grip factor) the coasting lateral limit ``a_lim(v)`` (the root of the
  cornering margin in the lateral acceleration); at each speed, at ``N`` points
  (:data:`ENV_ELLIPSE_NODES`) across the ellipse, the exact limits. With ``r = a_y / a_lim(v)``
  and ``c = sqrt(1 - r^2)`` (the ellipse factor), the points are uniform in
  ``s = r / (r + c)``, 0 on a straight and 1 at the lateral limit. A point ``(v, a_y)`` is read
  in its cell bilinearly: linear in ``v^2`` along the speeds (drag, downforce and their load
  transfer are linear in ``v^2``: exact there) and in ``s`` across. ``s`` is linear in ``r``
  near a straight, where the inner wheel's load (which limits the brake and the drive force)
  falls linearly with ``a_y``, and linear in ``c`` near the lateral limit, where the friction
  ellipse takes the limits to zero like ``c``; one coordinate that is neither (``r`` or ``c``
  alone) needs ten times the points for the same error.

The errors against the exact model are checked for every bundled car
(``tests/unit/vehicle/test_envelope.py``); their sizes are in
``docs/methods/lap-simulation.md``.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from lapsim._jit import njit, register_jitable
from lapsim.vehicle.brakes import brake_wheel_shares
from lapsim.vehicle.limits import (
    FRONT,
    REAR,
    accel_lat_limit,
    axle_force_limit,
    capped_curvature,
    cornering_margin,
    cornering_resistance,
    speed_bound_at,
)
from lapsim.vehicle.loads import resistance
from lapsim.vehicle.powertrain import drive_wheel_shares
from lapsim.vehicle.table import speed_grip

#: Tightest curvature of the bound table; tighter points are solved exactly. [1/m]
KAPPA_MAX = 1.0
#: Nodes of the bound table. [-]
BOUND_NODES = 256
#: Speed step of the brake, drive and resistance tables. [m s^-1]
ENV_SPEED_STEP = 1.0
#: Ellipse factors of those tables, 0 to 1. [-]
ENV_ELLIPSE_NODES = 33
#: Relative step of the finite differences of the margin for the bound's slopes. [-]
_SLOPE_REL = 1e-6
#: The force limit of an axle that does not carry the force (finite, to interpolate). [N]
_NO_LIMIT = 1e15


class EnvelopeCell(NamedTuple):
    """Where a point (speed, lateral acceleration) lies in the envelope's grid: its cell's
    speed and ellipse node, and its weights along the speeds and across."""

    speed: int  # [-]
    ellipse: int  # [-]
    weight_speed: float  # [-] linear in v^2
    weight_ellipse: float  # [-] in s = r / (r + c) (see the module text)


# --- building ---------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _margin_slope_x(p, tab, x, speed):
    """d bound / dx at a node ``x`` whose bound is ``speed`` (below the top speed). [m^1/2 s^-1]

    With m(u, kappa) the cornering margin at v^2 = u: du/dkappa = -m_kappa / m_u, and
    dkappa/dx = -2 / x^3."""
    kappa = 1.0 / (x * x)
    u = speed * speed
    hu = _SLOPE_REL * u
    hk = _SLOPE_REL * kappa
    m_u = (
        cornering_margin(p, tab, math.sqrt(u + hu), (u + hu) * kappa)
        - cornering_margin(p, tab, math.sqrt(u - hu), (u - hu) * kappa)
    ) / (2.0 * hu)
    m_k = (
        cornering_margin(p, tab, speed, u * (kappa + hk))
        - cornering_margin(p, tab, speed, u * (kappa - hk))
    ) / (2.0 * hk)
    if m_u == 0.0:
        return 0.0
    du_dk = -m_k / m_u
    return du_dk * (-2.0 / (x * x * x)) / (2.0 * speed)


@njit(cache=True, nogil=True)
def _build_bound(p, tab, x0, x1, n):
    """The bound and its slope at ``n`` nodes from ``x0`` to ``x1`` in x = |kappa|^-1/2."""
    speed = np.empty(n)
    slope = np.empty(n)
    dx = (x1 - x0) / (n - 1)
    cap = p.speed_cap
    guess = -1.0
    prev_kappa = 0.0
    for i in range(n):
        x = x0 + i * dx if i < n - 1 else x1
        kappa = 1.0 / (x * x)
        g = guess * prev_kappa / kappa if guess > 0.0 else -1.0
        v = speed_bound_at(p, tab, kappa, g)
        speed[i] = v
        # (at the last node, the curvature at which the car corners at its top speed, too:
        # the slope from below the top speed)
        slope[i] = _margin_slope_x(p, tab, x, v) if v < cap or i == n - 1 else 0.0
        guess = v * v if v < cap else -1.0
        prev_kappa = kappa
    return speed, slope


@njit(cache=True, nogil=True)
def _guess(values, q, m, n_ellipse):
    """A first guess of the root at node ``q`` (ellipse index ``m``): the line through the
    two nodes before it along the ellipse, or the node at the speed below. [N]"""
    if m >= 2:
        return max(2.0 * values[q - 1] - values[q - 2], 0.5 * values[q - 1])
    if m == 1:
        return values[q - 1]
    return values[q - n_ellipse] if q >= n_ellipse else -1.0


@njit(cache=True, nogil=True)
def _build_forces(p, tab, n_speed, n_ellipse, step):
    """The lateral limit per speed, and at every (speed, ellipse) node (row-major: the ellipse
    nodes of a speed together) the largest brake force and drive force each axle allows
    (the tyres' limits: no brake system cap) and the cornering resistance."""
    size = n_speed * n_ellipse
    a_lim = np.empty(n_speed)  # the lateral limit at each speed of the grid
    brake_f = np.empty(size)
    brake_r = np.empty(size)
    drive_f = np.empty(size)
    drive_r = np.empty(size)
    res = np.empty(size)
    bf, br = brake_wheel_shares(p)
    df, dr = drive_wheel_shares(p)
    guess = -1.0
    for k in range(n_speed):
        v = k * step
        a = accel_lat_limit(p, tab, v, guess)
        a_lim[k] = a
        guess = a
        gfac = speed_grip(p, tab, v)
        for m in range(n_ellipse):
            s = m / (n_ellipse - 1)
            ay = a * math.sin(math.atan2(s, 1.0 - s))  # r / (r + c) = s
            r = cornering_resistance(p, tab, v, ay, gfac)
            q = k * n_ellipse + m
            res[q] = r
            brake_f[q] = axle_force_limit(
                p, v, ay, gfac, FRONT, bf, -1.0, r, np.inf, _guess(brake_f, q, m, n_ellipse)
            )
            brake_r[q] = axle_force_limit(
                p, v, ay, gfac, REAR, br, -1.0, r, np.inf, _guess(brake_r, q, m, n_ellipse)
            )
            drive_f[q] = axle_force_limit(
                p, v, ay, gfac, FRONT, df, 1.0, r, _NO_LIMIT, _guess(drive_f, q, m, n_ellipse)
            )
            drive_r[q] = axle_force_limit(
                p, v, ay, gfac, REAR, dr, 1.0, r, _NO_LIMIT, _guess(drive_r, q, m, n_ellipse)
            )
    return a_lim, brake_f, brake_r, drive_f, drive_r, res


def build(p, tab) -> tuple[dict[str, Any], np.ndarray]:
    """The envelope of the car ``(p, tab)``: the layout fields it fills in
    (:class:`~lapsim.vehicle.table.TableLayout`, indices counted from the end of ``tab``) and
    its tables, to be appended to ``tab``."""
    parts: list[np.ndarray] = []
    fields: dict[str, Any] = {}
    at = int(tab.shape[0])

    def put(name: str, values: np.ndarray) -> None:
        nonlocal at
        fields[name] = at
        parts.append(np.ascontiguousarray(values, dtype=float))
        at += int(values.shape[0])

    cap = float(p.speed_cap)
    kappa_cap = float(capped_curvature(p, tab)) if p.load_sens_lat <= 0.0 else 0.0
    fields["bound_kappa_cap"] = kappa_cap
    if p.load_sens_lat <= 0.0 and kappa_cap < KAPPA_MAX:
        x0 = 1.0 / math.sqrt(KAPPA_MAX)
        x1 = 1.0 / math.sqrt(kappa_cap) if kappa_cap > 0.0 else 1.0 / math.sqrt(1e-9)
        speed, slope = _build_bound(p, tab, x0, x1, BOUND_NODES)
        fields.update(bound_x0=x0, bound_dx=(x1 - x0) / (BOUND_NODES - 1), n_bound=BOUND_NODES)
        put("bound_speed", speed)
        put("bound_slope", slope)
    n_speed = int(math.ceil(cap / ENV_SPEED_STEP)) + 2
    a_lim, brake_f, brake_r, drive_f, drive_r, res = _build_forces(
        p, tab, n_speed, ENV_ELLIPSE_NODES, ENV_SPEED_STEP
    )
    fields.update(env_step=ENV_SPEED_STEP, n_env_speed=n_speed, n_env_ellipse=ENV_ELLIPSE_NODES)
    put("accel_lat_max", a_lim)
    n_c = ENV_ELLIPSE_NODES
    put("brake_front", _with_slopes(brake_f, n_c))
    put("brake_rear", _with_slopes(brake_r, n_c))
    put("drive_front", _with_slopes(drive_f, n_c))
    put("drive_rear", _with_slopes(drive_r, n_c))
    if p.layout.has_slip:
        put("resistance", _with_slopes(res, n_c))
    return fields, np.concatenate(parts)


# --- reading ----------------------------------------------------------------------------------


@register_jitable
def _hermite(tab, at_v, at_s, n, x0, dx, x):
    """The bound table's cubic Hermite interpolant at ``x`` and its slope d/dx."""
    pos = (x - x0) / dx
    i = int(pos)
    if i < 0:
        i = 0
    elif i > n - 2:
        i = n - 2
    s = pos - i
    v0 = tab[at_v + i]
    v1 = tab[at_v + i + 1]
    m0 = tab[at_s + i] * dx
    m1 = tab[at_s + i + 1] * dx
    s2 = s * s
    s3 = s2 * s
    value = (
        (2.0 * s3 - 3.0 * s2 + 1.0) * v0
        + (s3 - 2.0 * s2 + s) * m0
        + (3.0 * s2 - 2.0 * s3) * v1
        + (s3 - s2) * m1
    )
    slope = 6.0 * (s2 - s) * (v0 - v1) + (3.0 * s2 - 4.0 * s + 1.0) * m0 + (3.0 * s2 - 2.0 * s) * m1
    return value, slope / dx


@register_jitable(inline="always")
def bound_at(p, tab, curvature_abs):
    """The vehicle-dynamics speed bound on a curvature (magnitude), capped at the top speed:
    the highest speed at which the car can coast through it. [m s^-1]"""
    lay = p.layout
    if curvature_abs <= lay.bound_kappa_cap or curvature_abs < 1e-12:
        return p.speed_cap
    if lay.n_bound == 0 or curvature_abs > KAPPA_MAX:
        return speed_bound_at(p, tab, curvature_abs, -1.0)
    x = 1.0 / math.sqrt(curvature_abs)
    value, _ = _hermite(
        tab, lay.bound_speed, lay.bound_slope, lay.n_bound, lay.bound_x0, lay.bound_dx, x
    )
    return min(value, p.speed_cap)


@register_jitable
def bound_slope_at(p, tab, curvature):
    """d bound / d kappa of :func:`bound_at` at a signed curvature (0 where the top speed caps
    it). [m^2 s^-1]"""
    lay = p.layout
    ka = abs(curvature)
    if ka <= lay.bound_kappa_cap or ka < 1e-12:
        return 0.0
    sign = 1.0 if curvature > 0.0 else -1.0
    if lay.n_bound == 0 or ka > KAPPA_MAX:
        h = _SLOPE_REL * ka
        up = speed_bound_at(p, tab, ka + h, -1.0)
        down = speed_bound_at(p, tab, ka - h, -1.0)
        return sign * (up - down) / (2.0 * h)
    x = 1.0 / math.sqrt(ka)
    value, slope_x = _hermite(
        tab, lay.bound_speed, lay.bound_slope, lay.n_bound, lay.bound_x0, lay.bound_dx, x
    )
    if value >= p.speed_cap:
        return 0.0
    return sign * slope_x * (-0.5 * x * x * x)


@register_jitable
def envelope_cell(p, tab, speed, accel_lat):
    """The cell of the envelope's grid that holds (``speed``, ``accel_lat``), the lateral
    acceleration's magnitude; a point beyond the lateral limit is read at it."""
    lay = p.layout
    step = lay.env_step
    k = int(speed / step)
    if k > lay.n_env_speed - 2:
        k = lay.n_env_speed - 2
    v0 = k * step
    v1 = v0 + step
    wv = (speed * speed - v0 * v0) / (v1 * v1 - v0 * v0)
    a0 = tab[lay.accel_lat_max + k]
    a_lim = a0 + wv * (tab[lay.accel_lat_max + k + 1] - a0)
    r = accel_lat / a_lim
    s = r / (r + math.sqrt(1.0 - r * r)) if r < 1.0 else 1.0
    last = lay.n_env_ellipse - 1
    pos = s * last
    m = int(pos)
    if m > last - 1:
        m = last - 1
    return EnvelopeCell(k, m, wv, pos - m)


@register_jitable
def _across(tab, q, w):
    """A row of an envelope table at ``w`` in the cell whose first node's value is at ``q``:
    the cubic Hermite polynomial of the two nodes' values and slopes (values and slopes
    interleaved: ``tab[q]``, ``tab[q + 1]`` are a node's value and slope, per cell)."""
    y0 = tab[q]
    d0 = tab[q + 1]
    y1 = tab[q + 2]
    d1 = tab[q + 3]
    w2 = w * w
    return (
        y0 + w * d0 + w2 * (3.0 * (y1 - y0) - 2.0 * d0 - d1) + w2 * w * (2.0 * (y0 - y1) + d0 + d1)
    )


@register_jitable
def envelope_value(p, tab, start, cell):
    """The value of the envelope table at ``start`` in a :class:`EnvelopeCell`: linear in
    v^2 between its two speeds, a cubic across the ellipse (:func:`_across`)."""
    row = 2 * p.layout.n_env_ellipse
    q = start + cell.speed * row + 2 * cell.ellipse
    wc = cell.weight_ellipse
    low = _across(tab, q, wc)
    high = _across(tab, q + row, wc)
    return low + cell.weight_speed * (high - low)


def _with_slopes(values: np.ndarray, n_ellipse: int) -> np.ndarray:
    """A table of node values (the ellipse nodes of a speed together) as the lookup reads it:
    each node's value and its slope per cell, interleaved; the slope that of the nodes on
    either side (Catmull-Rom), one-sided at the ends."""
    rows = values.reshape(-1, n_ellipse)
    slope = np.empty_like(rows)
    slope[:, 1:-1] = 0.5 * (rows[:, 2:] - rows[:, :-2])
    slope[:, 0] = rows[:, 1] - rows[:, 0]
    slope[:, -1] = rows[:, -1] - rows[:, -2]
    return np.stack([rows, slope], axis=-1).reshape(-1)


@register_jitable
def resistance_in(p, tab, speed, cell):
    """The cornering resistance at ``speed`` in a cell: drag and rolling resistance in closed
    form, and the tyres' slip drag from the table for a car with a slip model. [N]"""
    if p.layout.has_slip:
        return envelope_value(p, tab, p.layout.resistance, cell)
    return resistance(p, speed)


@register_jitable
def brake_force_in(p, tab, cell):
    """The largest brake force in a cell (:func:`lapsim.vehicle.limits.brake_capacity`): the
    smaller of the axles' limits, each tabulated alone (the min of two smooth tables keeps
    the kink where the axle that locks first changes, which one table would blur), at most the
    brake system's. [N]"""
    lay = p.layout
    front = envelope_value(p, tab, lay.brake_front, cell)
    rear = envelope_value(p, tab, lay.brake_rear, cell)
    return min(max(min(front, rear), 0.0), p.brake_force)


@register_jitable(inline="always")
def drive_force_in(p, tab, cell):
    """The largest drive force in a cell (:func:`lapsim.vehicle.limits.traction_capacity`):
    the smaller of the driven axles' limits. [N]

    Both axles' tables are read: an axle that is not driven has the force limit
    :data:`_NO_LIMIT` at every node, with slopes 0 (its wheels' share of the drive force is 0,
    :func:`~lapsim.vehicle.limits.axle_force_limit` gives the cap), so the other axle's limit
    is the smaller. (No branch: numba inlines this into the driving pass, and a value set in a
    branch of an inlined function trips its inliner's scope check.)"""
    lay = p.layout
    front = envelope_value(p, tab, lay.drive_front, cell)
    rear = envelope_value(p, tab, lay.drive_rear, cell)
    return max(min(front, rear), 0.0)
