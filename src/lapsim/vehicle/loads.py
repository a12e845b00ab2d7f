"""Normal loads on the axles and wheels, and how the lateral force is shared by the axles.

Steady-state: a longitudinal acceleration ``ax`` moves ``m ax h / L`` from the front to the
rear axle; a lateral acceleration ``ay`` moves ``c_i ay`` from the inner to the outer wheel of
each axle, ``c_i`` the axle's lateral transfer gradient (:attr:`VehicleParams.transfer_front`
and ``transfer_rear``: from the springs, bars and roll centres of
:mod:`lapsim.vehicle.suspension`, or for a rigid body ``m h / t_i`` times the axle's share of
the roll moment, :func:`lateral_load_transfer`); downforce adds to each axle by the aero
balance. In a steady corner the yaw moments balance, so the front axle gives ``m ay b / L`` and
the rear ``m ay a / L`` of the lateral force (``a`` and ``b`` the distances from the centre of
gravity to the front and rear axle).

Signs: ``ax`` positive forward; ``ay`` positive to the left (a left-hand corner), which loads
the right-hand wheels. Plain arithmetic, see :mod:`lapsim.vehicle.aero`.

References
----------
W. F. Milliken and D. L. Milliken, *Race Car Vehicle Dynamics*, 1995, ch. 18 (load transfer);
T. D. Gillespie, *Fundamentals of Vehicle Dynamics*, 1992, ch. 6 (steady-state cornering).
"""

from __future__ import annotations

from lapsim._jit import register_jitable
from lapsim.vehicle.aero import downforce, drag_force
from lapsim.vehicle.tire import rolling_resistance


@register_jitable
def longitudinal_load_transfer(mass, accel_long, cg_height, wheelbase):
    """Load moved from the front axle to the rear axle by a longitudinal acceleration.

    Parameters
    ----------
    mass : float
        Vehicle mass. [kg]
    accel_long : float
        Longitudinal acceleration, positive forward (braking is negative). [m s^-2]
    cg_height : float
        Height of the centre of gravity above the ground. [m]
    wheelbase : float
        Distance between the axles. [m]

    Returns
    -------
    float
        m ax h / L, added to the rear axle and taken from the front. [N]

    >>> round(longitudinal_load_transfer(1000.0, 9.81, 0.5, 2.5), 1)
    1962.0
    """
    return mass * accel_long * cg_height / wheelbase


@register_jitable
def lateral_load_transfer(mass, accel_lat, cg_height, track, roll_share):
    """Load moved from the left to the right wheel of one axle by a lateral acceleration.

    Parameters
    ----------
    mass : float
        Vehicle mass. [kg]
    accel_lat : float
        Lateral acceleration, positive to the left. [m s^-2]
    cg_height : float
        Height of the centre of gravity. [m]
    track : float
        Track width of this axle. [m]
    roll_share : float
        Share of the roll moment this axle carries. [-]

    Returns
    -------
    float
        m ay h share / track, added to the right wheel and taken from the left. [N]

    >>> round(lateral_load_transfer(1000.0, 9.81, 0.5, 1.5, 0.5), 1)
    1635.0
    """
    return mass * accel_lat * cg_height * roll_share / track


@register_jitable
def axle_loads(p, speed, accel_long):
    """Front and rear axle loads: weight, downforce and longitudinal load transfer. [N]

    ``p`` is a :class:`~lapsim.vehicle.params.VehicleParams`.
    """
    weight = p.mass * p.gravity
    lift = downforce(speed, p.lift_area, p.air_density)
    shift = longitudinal_load_transfer(p.mass, accel_long, p.cg_height, p.wheelbase)
    front = weight * p.weight_front + lift * p.aero_front - shift
    rear = weight * (1.0 - p.weight_front) + lift * (1.0 - p.aero_front) + shift
    return front, rear


@register_jitable
def wheel_loads(p, speed, accel_long, accel_lat):
    """Normal loads of the front-left, front-right, rear-left and rear-right wheel. [N]

    :func:`axle_loads` shared by the wheels, with each axle's lateral load transfer
    ``accel_lat * p.transfer_front`` (``transfer_rear``). With ``accel_lat >= 0`` the left
    wheels are the inner ones.
    """
    front, rear = axle_loads(p, speed, accel_long)
    roll_f = accel_lat * p.transfer_front
    roll_r = accel_lat * p.transfer_rear
    return 0.5 * front - roll_f, 0.5 * front + roll_f, 0.5 * rear - roll_r, 0.5 * rear + roll_r


@register_jitable
def lateral_force_split(p, force_lat):
    """Lateral force of the front and rear axle that balances the yaw moment in a steady
    corner: ``F b / L`` and ``F a / L``. [N]

    >>> from types import SimpleNamespace
    >>> lateral_force_split(SimpleNamespace(cg_to_front=1.2, cg_to_rear=1.8, wheelbase=3.0), 3000.0)
    (1800.0, 1200.0)
    """
    return (force_lat * p.cg_to_rear / p.wheelbase, force_lat * p.cg_to_front / p.wheelbase)


@register_jitable
def resistance(p, speed):
    """Drag plus rolling resistance on the weight and downforce. [N]"""
    load = p.mass * p.gravity + downforce(speed, p.lift_area, p.air_density)
    return drag_force(speed, p.drag_area, p.air_density) + rolling_resistance(p.rolling, load)
