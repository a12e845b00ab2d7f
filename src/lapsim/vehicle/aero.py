"""Aerodynamic forces on the whole car.

Like every physics module of :mod:`lapsim.vehicle`, the functions are plain arithmetic on their
arguments, registered with numba (``register_jitable``): the lap simulation's compiled kernel
calls them compiled, and the optimal control calls the very same functions on CasADi symbols
(numbers and numpy arrays work too). Every argument is SI.

References
----------
W. F. Milliken and D. L. Milliken, *Race Car Vehicle Dynamics*, SAE, 1995, ch. 4 (drag and
lift force = 0.5 rho C A v^2).
"""

from __future__ import annotations

from lapsim._jit import register_jitable


@register_jitable
def drag_force(speed, drag_area, air_density):
    """Aerodynamic drag, 0.5 rho (Cd A) v^2.

    Parameters
    ----------
    speed : float
        Air speed (no wind: road speed). [m s^-1]
    drag_area : float
        Drag coefficient times frontal area, Cd A. [m^2]
    air_density : float
        Air density. [kg m^-3]

    Returns
    -------
    float
        Drag force, opposing the motion. [N]

    >>> round(drag_force(50.0, 0.8, 1.225), 1)
    1225.0
    """
    return 0.5 * air_density * drag_area * speed * speed


@register_jitable
def downforce(speed, lift_area, air_density):
    """Aerodynamic downforce, 0.5 rho (Cl A) v^2 (negative for a car that lifts).

    Parameters
    ----------
    speed : float
        Air speed. [m s^-1]
    lift_area : float
        Lift coefficient times reference area, positive for downforce. [m^2]
    air_density : float
        Air density. [kg m^-3]

    Returns
    -------
    float
        Downforce, pushing the car onto the road. [N]

    >>> round(downforce(50.0, 3.0, 1.225), 1)
    4593.8
    """
    return 0.5 * air_density * lift_area * speed * speed
