"""A rounded corner for the optimal control: the smooth maximum.

A rule of the lap simulation with a corner in it (the clutch slipping below the launch speed,
:func:`lapsim.vehicle.powertrain.clutch_slip_smooth`; drive or brake, never both,
:func:`lapsim.optimize.ocp_models.drive_and_brake`) has a smooth variant for a solver that
needs second derivatives (the minimum-time optimal control); :func:`smooth_max` rounds the
corner. Plain arithmetic on its arguments through ``ops`` (``math``, ``numpy`` or ``casadi``).
"""

from __future__ import annotations

import math


def smooth_max(a, b, width, ops=math):
    """``max(a, b)`` with the corner rounded over ``width`` (in the unit of ``a``, ``b``).

    ``0.5 (a + b + sqrt((a - b)^2 + width^2))``: above ``max(a, b)`` by ``width / 2`` where
    ``a = b``, by less than ``width^2 / (4 |a - b|)`` elsewhere.

    >>> smooth_max(3.0, 1.0, 0.0), round(smooth_max(1.0, 1.0, 0.2), 6)
    (3.0, 1.1)
    """
    return 0.5 * (a + b + ops.sqrt((a - b) * (a - b) + width * width))
