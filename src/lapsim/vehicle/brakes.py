"""Brakes: how the brake force is shared by the wheels.

A fixed share ``bias`` of the brake force goes to the front axle, the rest to the rear, and
each axle's share is split equally between its two wheels (one hydraulic circuit per axle, no
per-wheel modulation): in a corner the inner wheel, with less load, locks first. The lap
simulation (:mod:`lapsim.vehicle.limits`) and the optimal control both read these shares.

References
----------
R. Limpert, *Brake Design and Safety*, 3rd ed., SAE, 2011, ch. 7 (braking force distribution).
"""

from __future__ import annotations

from lapsim._jit import register_jitable


@register_jitable
def brake_wheel_shares(p):
    """Share of the total brake force on each front wheel and on each rear wheel. [-]

    >>> from types import SimpleNamespace
    >>> brake_wheel_shares(SimpleNamespace(brake_front=0.6))
    (0.3, 0.2)
    """
    return 0.5 * p.brake_front, 0.5 * (1.0 - p.brake_front)
