"""Body roll, suspension travel and the roll-stiffness split: a steady-state spring-mass model.

The sprung body rolls about the roll axis, the line through the front and rear roll centres
(heights ``z_f``, ``z_r`` above the ground). Under a lateral acceleration ``ay`` the body's
weight acts at the roll arm ``h' = h - z_a`` above the roll axis (``z_a`` the axis height
under the centre of gravity, ``z_f + (z_r - z_f) a / L``), so the roll moment is
``m ay h'`` plus the moment of the weight displaced sideways by the roll, ``m g h' phi``.
The axles resist it with their roll stiffnesses::

    K_i = k_i MR_i^2 t_i^2 / 2 + K_bar,i      (springs at the wheel, plus the anti-roll bar)
    phi = m h' ay / (K_f + K_r - m g h')      (the roll angle)

Each axle's lateral load transfer is its elastic part, the moment its springs and bar carry,
plus its geometric part, its share of the lateral force acting at its roll centre::

    dF_i = (K_i phi + m s_i ay z_i) / t_i     (s_f = b / L, s_r = a / L)

Both are linear in ``ay``: :func:`lateral_transfer_gradients` gives ``dF_i / ay`` of each
axle, the numbers the wheel loads use (:func:`lapsim.vehicle.loads.wheel_loads`), so that the
lap simulation and the optimal control see the springs, the bars and the roll centres. With
load-sensitive tyres the axle that carries more of the transfer loses grip: the roll-stiffness
split moves the cornering limit and the balance.

Wheel travel, compression positive, from the static ride height: the heave of the axle's
springs under its load change (downforce, longitudinal load transfer; the bars do not act in
heave) plus the roll, ``+- t_i phi / 2``. Bump travel is what is left above the static ride
height (``travel - static_travel``); ``static_travel`` is the droop travel below it. The ride
height is taken as set back to the same static position after a change of springs or weight
(as a team does with the spring perches).

What this leaves out: dampers (steady state only), the unsprung masses (the whole mass rolls),
anti-dive and anti-squat geometry (the longitudinal load transfer goes through the springs),
roll-centre migration, tyre vertical stiffness, and the bump stop's own force (the model marks
where the suspension would bottom out; it does not change the loads there).

References
----------
W. F. Milliken and D. L. Milliken, *Race Car Vehicle Dynamics*, 1995, ch. 16 and 18;
T. D. Gillespie, *Fundamentals of Vehicle Dynamics*, 1992, ch. 8.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, NamedTuple

import numpy as np
from pydantic import model_validator

from lapsim.vehicle.quantity import _LENGTH_HINTS, QuantityField, _fail, _Model, _num

if TYPE_CHECKING:
    from lapsim.vehicle.config import Vehicle

_RATE = {"display": "N/mm", "hints": ("N/mm", "lbf/in")}
_BAR = {"display": "N*m/deg", "hints": ("N*m/deg",)}


class Suspension(_Model):
    """Springs, anti-roll bars, roll centres and travel (see the module text for the model).

    Attributes
    ----------
    spring_rate_front, spring_rate_rear : float
        Rate of one spring of the axle. [N/m]
    motion_ratio_front, motion_ratio_rear : float, default 1
        Spring compression per wheel compression; the wheel rate is ``k MR^2``. [-]
    anti_roll_bar_front, anti_roll_bar_rear : float, default 0
        Roll stiffness of the axle's anti-roll bar, at the wheels. [N m/rad]
    roll_centre_height_front, roll_centre_height_rear : float
        Height of the axle's roll centre above the ground (below the ground: negative). [m]
    travel : float
        Wheel travel from full droop to the bump stop. [m]
    static_travel : float
        The part of ``travel`` taken by the static load: the droop travel below the static
        ride height; ``travel - static_travel`` is left in bump. [m]
    """

    spring_rate_front: Annotated[float, QuantityField("N/m", ge=1e3, le=1e6, **_RATE)]
    spring_rate_rear: Annotated[float, QuantityField("N/m", ge=1e3, le=1e6, **_RATE)]
    motion_ratio_front: Annotated[float, QuantityField("1", ge=0.1, le=3.0)] = 1.0
    motion_ratio_rear: Annotated[float, QuantityField("1", ge=0.1, le=3.0)] = 1.0
    anti_roll_bar_front: Annotated[float, QuantityField("N*m/rad", ge=0, le=1e7, **_BAR)] = 0.0
    anti_roll_bar_rear: Annotated[float, QuantityField("N*m/rad", ge=0, le=1e7, **_BAR)] = 0.0
    roll_centre_height_front: Annotated[float, QuantityField("m", ge=-0.5, le=1.5, **_LENGTH_HINTS)]
    roll_centre_height_rear: Annotated[float, QuantityField("m", ge=-0.5, le=1.5, **_LENGTH_HINTS)]
    travel: Annotated[float, QuantityField("m", gt=0.005, le=1.0, **_LENGTH_HINTS)]
    static_travel: Annotated[float, QuantityField("m", ge=0, le=1.0, **_LENGTH_HINTS)]

    @model_validator(mode="after")
    def _check(self) -> Suspension:
        if not self.static_travel < self.travel:
            raise _fail(
                f"= {_num(self.static_travel)} m must be less than travel "
                f"({_num(self.travel)} m): the static load cannot take all the travel",
                key="static_travel",
            )
        return self

    @property
    def bump_travel(self) -> float:
        """Travel left above the static ride height, ``travel - static_travel``. [m]"""
        return self.travel - self.static_travel


# --- the formulas (plain arithmetic: floats, arrays or CasADi expressions) ------------------


def wheel_rate(spring_rate, motion_ratio):
    """Rate of a spring at its wheel, ``k MR^2``. [N/m]

    >>> wheel_rate(40e3, 0.5)
    10000.0
    """
    return spring_rate * motion_ratio * motion_ratio


def axle_roll_stiffness(wheel_rate_, track, bar):
    """Roll stiffness of an axle: its two wheel rates at half the track apart,
    ``k_w t^2 / 2``, plus its anti-roll bar. [N m/rad]

    >>> axle_roll_stiffness(40e3, 1.5, 5e3)
    50000.0
    """
    return wheel_rate_ * track * track / 2.0 + bar


def roll_arm(cg_height, rc_front, rc_rear, weight_front):
    """Height of the centre of gravity above the roll axis, ``h - z_f - (z_r - z_f) a / L``
    (``a / L = 1 - weight_front``). [m]

    >>> round(roll_arm(0.5, 0.05, 0.15, 0.6), 12)
    0.41
    """
    return cg_height - (rc_front + (rc_rear - rc_front) * (1.0 - weight_front))


def roll_gradient(mass, gravity, arm, stiffness):
    """Roll angle per lateral acceleration, ``m h' / (K - m g h')``. [rad per m s^-2]

    >>> round(roll_gradient(1000.0, 9.81, 0.4, 100e3), 9)  # 400 / (100e3 - 3924)
    0.004163371
    """
    return mass * arm / (stiffness - mass * gravity * arm)


class RollModel(NamedTuple):
    """The numbers of :class:`Suspension` for the physics, SI (:func:`roll_model`)."""

    wheel_rate_front: float  # [N/m]
    wheel_rate_rear: float  # [N/m]
    stiffness_front: float  # roll stiffness of the axle [N m/rad]
    stiffness_rear: float  # [N m/rad]
    arm: float  # roll arm h' [m]
    gradient: float  # roll angle per lateral acceleration [rad per m s^-2]
    transfer_front: float  # lateral load transfer per lateral acceleration [N per m s^-2]
    transfer_rear: float  # [N per m s^-2]


def roll_model(vehicle: Vehicle, gravity: float) -> RollModel:
    """The roll model of a car with a ``suspension`` (:class:`RollModel`)."""
    s = vehicle.suspension
    assert s is not None
    ch, m = vehicle.chassis, vehicle.mass
    kw_f = wheel_rate(s.spring_rate_front, s.motion_ratio_front)
    kw_r = wheel_rate(s.spring_rate_rear, s.motion_ratio_rear)
    k_f = axle_roll_stiffness(kw_f, ch.track_front, s.anti_roll_bar_front)
    k_r = axle_roll_stiffness(kw_r, ch.track_rear, s.anti_roll_bar_rear)
    w_f = ch.weight_dist_front
    arm = roll_arm(ch.cg_height, s.roll_centre_height_front, s.roll_centre_height_rear, w_f)
    grad = roll_gradient(m, gravity, arm, k_f + k_r)
    t_f = (k_f * grad + m * w_f * s.roll_centre_height_front) / ch.track_front
    t_r = (k_r * grad + m * (1.0 - w_f) * s.roll_centre_height_rear) / ch.track_rear
    return RollModel(kw_f, kw_r, k_f, k_r, arm, grad, t_f, t_r)


def lateral_transfer_gradients(vehicle: Vehicle, gravity: float) -> tuple[float, float]:
    """Lateral load transfer of the front and of the rear axle per lateral acceleration: the
    load moved to the outer wheel [N per m s^-2].

    With a ``suspension``, from the roll model; without one, the rigid body's ``m h / t_i``
    shared by ``chassis.roll_stiffness_front`` (default: the weight distribution).
    """
    if vehicle.suspension is not None:
        model = roll_model(vehicle, gravity)
        return model.transfer_front, model.transfer_rear
    from lapsim.vehicle.loads import lateral_load_transfer

    ch, m, share = vehicle.chassis, vehicle.mass, vehicle.chassis.lateral_transfer_front
    return (
        lateral_load_transfer(m, 1.0, ch.cg_height, ch.track_front, share),
        lateral_load_transfer(m, 1.0, ch.cg_height, ch.track_rear, 1.0 - share),
    )


def check_roll(vehicle: Vehicle, gravity: float) -> str | None:
    """Why the car's roll model cannot hold the body up, or None: the roll axis must lie
    below the centre of gravity, and the roll stiffness must exceed the toppling moment
    ``m g h'``."""
    s = vehicle.suspension
    if s is None:
        return None
    model = roll_model(vehicle, gravity)
    if model.arm <= 0.0:
        return (
            f"the roll axis ({_num(vehicle.chassis.cg_height - model.arm)} m under the centre "
            f"of gravity) must lie below the centre of gravity ({_num(vehicle.chassis.cg_height)}"
            " m): lower roll_centre_height_front or roll_centre_height_rear"
        )
    topple = vehicle.mass * gravity * model.arm
    total = model.stiffness_front + model.stiffness_rear
    if total <= topple:
        return (
            f"the roll stiffness of springs and bars, {_num(total)} N m/rad, must be more than "
            f"the toppling moment m g h' = {_num(topple)} N m/rad: stiffer springs or "
            "anti-roll bars"
        )
    return None


class Travel(NamedTuple):
    """Body roll and wheel travel along a lap (:func:`lap_travel`), SI."""

    roll: np.ndarray  # roll angle, positive = the body leans to the right (a left turn) [rad]
    wheels: np.ndarray  # (4, n) compression of fl, fr, rl, rr from static ride height [m]
    bump: float  # travel available above the static ride height [m]
    droop: float  # travel available below it [m]

    @property
    def used(self) -> np.ndarray:
        """Largest compression of the four wheels at each point. [m]"""
        return np.max(self.wheels, axis=0)

    @property
    def bottoming(self) -> np.ndarray:
        """Where a wheel would reach its bump stop. [bool]"""
        return self.used > self.bump

    def margins(self) -> tuple[float, float]:
        """Least bump travel left over the lap at the front and at the rear axle (negative:
        the axle bottoms out). [m]"""
        return (
            float(self.bump - np.max(self.wheels[:2])),
            float(self.bump - np.max(self.wheels[2:])),
        )


def lap_travel(vehicle: Vehicle, speed, accel_long, accel_lat, gravity: float) -> Travel:
    """Body roll and the travel of each wheel at each point of a lap (arrays [SI])."""
    from lapsim.vehicle.aero import downforce
    from lapsim.vehicle.travel import wheel_travel

    s = vehicle.suspension
    assert s is not None
    model = roll_model(vehicle, gravity)
    ch, aero, m = vehicle.chassis, vehicle.aero, vehicle.mass
    roll, wheels = wheel_travel(
        np.ascontiguousarray(speed, dtype=float),
        np.ascontiguousarray(accel_long, dtype=float),
        np.ascontiguousarray(accel_lat, dtype=float),
        downforce(1.0, aero.lift_area, aero.air_density),
        aero.balance_front,
        m * ch.cg_height / ch.wheelbase,
        model.wheel_rate_front,
        model.wheel_rate_rear,
        model.gradient,
        ch.track_front,
        ch.track_rear,
    )
    return Travel(roll, wheels, float(s.bump_travel), float(s.static_travel))
