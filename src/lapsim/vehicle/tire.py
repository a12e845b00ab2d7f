"""Tyre friction: load sensitivity, the sampled pressure/speed grip factor, friction ellipse.

The friction force one tyre can give in one direction is

    F_max(Fz) = mu_ref * f(p, v) * (1 + k * (Fz / Fz_ref - 1)) * Fz,

with ``f(p, v)`` the grip response surface of the vehicle file at the set pressure (sampled
once per run, :func:`grip_factor`), ``k`` the load sensitivity (negative: friction falls as the
load rises) and ``Fz_ref`` the reference load. Longitudinal and lateral use are combined by an
ellipse: a tyre (or axle) using a share ``u_lat`` of its lateral capacity has the share
``sqrt(1 - u_lat^2)`` of its longitudinal capacity left.

The functions are plain arithmetic (see :mod:`lapsim.vehicle.aero`): compiled in the lap
simulation, on CasADi symbols in the optimal control. Only the ``*_bounded`` variants, which
the lap simulation uses to stay defined on any input, clip.

References
----------
H. B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., 2012, sec. 4.3 (load dependence of the peak
friction) and ch. 4 (Magic Formula); W. F. Milliken and D. L. Milliken, *Race Car Vehicle
Dynamics*, 1995, ch. 2 (friction circle/ellipse).
"""

from __future__ import annotations

import math

import numpy as np

from lapsim._jit import register_jitable

#: Lowest load factor the lap simulation lets the load-sensitivity law give (it keeps the
#: friction positive on huge loads; no real tyre load comes near it). [-]
LOAD_FACTOR_MIN = 0.05


@register_jitable
def load_factor(load, load_ref, sensitivity):
    """Load-sensitivity factor of the friction, ``1 + k (Fz / Fz_ref - 1)``. [-]

    >>> round(load_factor(6000.0, 3000.0, -0.1), 6)
    0.9
    """
    return 1.0 + sensitivity * (load / load_ref - 1.0)


@register_jitable
def tire_grip(mu, load, load_ref, sensitivity):
    """Largest friction force of one tyre in one direction, ``mu (1 + k (Fz/Fz_ref - 1)) Fz``.

    Parameters
    ----------
    mu : float
        Friction coefficient at the reference load, times the grip factor. [-]
    load : float
        Normal load on the tyre. [N]
    load_ref : float
        Reference load at which ``mu`` holds. [N]
    sensitivity : float
        Load sensitivity ``k``. [-]

    Returns
    -------
    float
        [N]

    >>> round(tire_grip(1.5, 6000.0, 3000.0, -0.1), 6)
    8100.0
    """
    return mu * load_factor(load, load_ref, sensitivity) * load


@register_jitable
def tire_grip_bounded(mu, load, load_ref, sensitivity):
    """:func:`tire_grip` for any load: 0 for a lifted tyre (``load <= 0``), the load factor
    floored at :data:`LOAD_FACTOR_MIN`. [N]"""
    if load <= 0.0:
        return 0.0
    factor = load_factor(load, load_ref, sensitivity)
    if factor < LOAD_FACTOR_MIN:
        factor = LOAD_FACTOR_MIN
    return mu * factor * load


@register_jitable
def rolling_resistance(coefficient, load):
    """Rolling resistance of a tyre (or of the car) on a normal ``load``, ``c_rr Fz``. [N]"""
    return coefficient * load


@register_jitable
def ellipse_factor(usage):
    """Share of the longitudinal capacity left by a lateral ``usage`` of the capacity, on the
    friction ellipse: ``sqrt(1 - usage^2)``, 0 once the usage reaches 1. [-]

    >>> round(ellipse_factor(0.6), 6)
    0.8
    """
    rest = 1.0 - usage * usage
    if rest <= 0.0:
        return 0.0
    return math.sqrt(rest)


@register_jitable
def ellipse_excess(usage_long, usage_lat):
    """Friction ellipse as a constraint, ``usage_long^2 + usage_lat^2 - 1 <= 0``. [-]

    The largest ``usage_long`` it allows is :func:`ellipse_factor` of ``usage_lat``.
    """
    return usage_long * usage_long + usage_lat * usage_lat - 1.0


@register_jitable
def uniform_lookup(x, step, values):
    """Linear interpolation in ``values`` sampled at 0, step, 2 step, ...; beyond the ends the
    end values hold."""
    pos = x / step
    if pos <= 0.0:
        return values[0]
    i = int(pos)
    if i >= values.shape[0] - 1:
        return values[values.shape[0] - 1]
    frac = pos - i
    return values[i] + frac * (values[i + 1] - values[i])


@register_jitable
def grip_factor(speed, grip_speed, grip_value):
    """Pressure/speed grip factor at ``speed``, interpolated in the sampled surface. [-]

    ``grip_speed`` is a uniform grid starting at 0 (:attr:`VehicleTables.grip_speed`).
    """
    return uniform_lookup(speed, grip_speed[1] - grip_speed[0], grip_value)


@register_jitable
def slip_drag(force, slip):
    """Drag of a tyre (or axle) giving lateral ``force`` at a slip angle ``slip``. [N]

    The slip dissipates ``F v sin(a)``, so in a steady corner the car needs that much drive
    power more: a resistance of ``F sin(a)``, written ``F a`` (for the slip angles of a tyre
    below its peak the two differ by less than 0.2 %).
    """
    return force * slip


def magic_formula(slip, peak, b, c, e, ops=math):
    """Lateral tyre force ``D sin(C atan(B a - E (B a - atan(B a))))``. [N]

    Parameters
    ----------
    slip : slip angle a. [rad]
    peak : peak force D. [N]
    b, c, e : the Magic Formula's stiffness, shape and curvature factors. [-]
    ops : module
        Where ``sin`` and ``atan`` come from: :mod:`math` for numbers, ``casadi`` for symbols.

    >>> round(magic_formula(0.05, 1000.0, 10.0, 2.5, 1.0), 3)
    884.473
    """
    x = b * slip
    return peak * ops.sin(c * ops.atan(x - e * (x - ops.atan(x))))


def magic_formula_slip(ratio, b, c, e, largest=0.95):
    """Slip angle at which the Magic Formula gives ``ratio`` of its peak (rising branch). [rad]

    ``ratio`` (array) is clipped to [0, ``largest``] (1: the slip of the peak, where the force
    no longer grows with the slip; a start for an optimizer stays below it); Newton on
    ``x - E (x - atan x) = tan(asin(r) / C)``, monotone for E <= 1.
    """
    ratio = np.clip(np.abs(ratio), 0.0, largest)
    inner = np.tan(np.arcsin(ratio) / c)
    x = inner.copy()
    for _ in range(30):
        residual = x - e * (x - np.arctan(x)) - inner
        x = x - residual / (1.0 - e + e / (1.0 + x * x))
    return x / b


def slip_table(b, c, e, count: int = 65) -> tuple[np.ndarray, np.ndarray]:
    """Slip angle against the used share of the peak force, 0 to 1, for :func:`slip_drag`.

    Returns the uniform grid of shares and the slip angles of :func:`magic_formula_slip`.
    [-], [rad]
    """
    usage = np.linspace(0.0, 1.0, count)
    return usage, magic_formula_slip(usage, b, c, e, largest=1.0)
