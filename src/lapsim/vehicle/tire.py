"""Tire friction: load sensitivity, pressure/speed response surface and the friction ellipse.

The peak friction coefficient of one tire is

    mu(Fz) = mu_ref * f(p, v) * (1 + k_load * (Fz / Fz_ref - 1)),

where ``f(p, v)`` is the grip response surface of the vehicle file (evaluated once per run at
the set pressure; see :meth:`lapsim.vehicle.config.Tire.grip_factor`), ``k_load`` the load
sensitivity (negative: friction falls as the load rises) and ``Fz_ref`` the reference load.
Longitudinal and lateral friction are combined by an ellipse: with a lateral demand ``ay`` out
of a lateral capacity ``ay_max`` the longitudinal capacity is scaled by
``sqrt(1 - (ay / ay_max)^2)``.

References
----------
H. B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., 2012, sec. 4.3 (load dependence of the peak
friction); W. F. Milliken and D. L. Milliken, *Race Car Vehicle Dynamics*, 1995, ch. 2 (friction
circle/ellipse).
"""

from __future__ import annotations

import math

from numba import njit

#: Lowest friction multiplier the load-sensitivity law may give (keeps mu > 0 on huge loads).
_LOAD_FACTOR_MIN = 0.05


@njit(cache=True)
def friction_coefficient(mu_ref, normal_load, load_ref, load_sensitivity, grip_factor):
    """Peak friction coefficient of one tire at a normal load.

    Parameters
    ----------
    mu_ref : float
        Peak friction coefficient at the reference load, pressure and speed. [-]
    normal_load : float
        Normal load on the tire, >= 0. [N]
    load_ref : float
        Reference load at which ``mu_ref`` holds. [N]
    load_sensitivity : float
        Relative change of mu per unit of ``normal_load / load_ref``; typically -0.1 to 0. [-]
    grip_factor : float
        Pressure/speed factor of the response surface at this speed. [-]

    Returns
    -------
    float
        Peak friction coefficient. [-]

    >>> round(friction_coefficient(1.5, 6000.0, 3000.0, -0.1, 1.0), 3)
    1.35
    """
    factor = 1.0 + load_sensitivity * (normal_load / load_ref - 1.0)
    if factor < _LOAD_FACTOR_MIN:
        factor = _LOAD_FACTOR_MIN
    return mu_ref * grip_factor * factor


@njit(cache=True)
def axle_force_capacity(mu_ref, axle_load, load_transfer, load_ref, load_sensitivity, grip_factor):
    """Largest friction force the two tires of one axle can give together.

    The axle load is shared equally, then ``load_transfer`` moves from the inner to the outer
    tire (the inner tire lifts, with zero load, once the transfer exceeds half the axle load).
    With a negative load sensitivity the transfer costs grip.

    Parameters
    ----------
    mu_ref : float
        Reference peak friction coefficient. [-]
    axle_load : float
        Normal load on the axle (both tires), >= 0. [N]
    load_transfer : float
        Load moved from the inner to the outer tire, >= 0. [N]
    load_ref, load_sensitivity, grip_factor : float
        As in :func:`friction_coefficient`. [N], [-], [-]

    Returns
    -------
    float
        Sum over both tires of mu(Fz) Fz. [N]

    >>> round(axle_force_capacity(1.0, 6000.0, 0.0, 3000.0, 0.0, 1.0), 6)
    6000.0
    """
    half = 0.5 * axle_load
    transfer = min(abs(load_transfer), half)
    outer = half + transfer
    inner = half - transfer
    # the load factor of friction_coefficient, inlined (this is the hottest line of a lap)
    scale = load_sensitivity / load_ref
    factor_outer = max(1.0 + load_sensitivity * (outer / load_ref - 1.0), _LOAD_FACTOR_MIN)
    factor_inner = max(1.0 + scale * inner - load_sensitivity, _LOAD_FACTOR_MIN)
    return mu_ref * grip_factor * (factor_outer * outer + factor_inner * inner)


@njit(cache=True)
def ellipse_factor(demand, capacity):
    """Share of the other direction's capacity left by a demand on the friction ellipse.

    Parameters
    ----------
    demand : float
        Force (or acceleration) used in one direction. [N]
    capacity : float
        Largest force (or acceleration) in that direction, > 0. [N]

    Returns
    -------
    float
        sqrt(1 - (demand / capacity)^2), 0 when the demand uses the whole capacity. [-]

    >>> round(ellipse_factor(0.6, 1.0), 6)
    0.8
    """
    if capacity <= 0.0:
        return 0.0
    ratio = demand / capacity
    rest = 1.0 - ratio * ratio
    if rest <= 0.0:
        return 0.0
    return math.sqrt(rest)
