"""Validated vehicle description: frozen pydantic models, SI inside.

Every physical field is declared with its SI unit by :func:`QuantityField`. On load a field
accepts a bare number (taken as SI) or a string with a unit (``"7000 rpm"``, ``"20.7 psi"``);
each field also carries a plausible range, and a bare number out of range gets a hint about the
unit that was probably meant::

    engine.rev_limit must be between 100 and 3000 rad/s (about 955 to 28600 rpm), got 7100;
    write '7100 rpm' for rpm

Error messages raised here name the field relative to its model; :mod:`lapsim.io.vehicle_files`
turns a pydantic ``ValidationError`` into one :class:`~lapsim.errors.ConfigError` that names the
file and the full dotted key.

>>> tire = Tire(radius=0.3, mu_long=1.1, mu_lat=1.0, load_ref=4000, pressure="32 psi")
>>> round(tire.pressure)
220632
"""

from typing import Annotated

import numpy as np
from pydantic import field_validator, model_validator

from lapsim.units import format_quantity
from lapsim.vehicle.engine_curve import (
    TorqueCurve,
    TorqueSynthesis,
    synthesize_torque_curve,
)
from lapsim.vehicle.grip_surface import (
    GripSurface,
    PolynomialGripSurface,
    TableGripSurface,
    _pressure_range,
    _pressures,
)
from lapsim.vehicle.powertrain_config import MAX_GEARS, Engine, Transmission
from lapsim.vehicle.quantity import (
    _LENGTH_HINTS,
    _PRESSURE,
    QuantityField,
    QuantityListField,
    QuantityPairField,
    TextField,
    _fail,
    _Model,
    _num,
)
from lapsim.vehicle.response import Turbo
from lapsim.vehicle.suspension import Suspension

__all__ = [
    "MAX_DESCRIPTION_LENGTH",
    "MAX_GEARS",
    "MAX_NAME_LENGTH",
    "Aero",
    "Brakes",
    "Chassis",
    "Engine",
    "GripSurface",
    "MagicFormula",
    "PolynomialGripSurface",
    "QuantityField",
    "QuantityListField",
    "QuantityPairField",
    "Suspension",
    "TableGripSurface",
    "Tire",
    "TorqueCurve",
    "TorqueSynthesis",
    "Transmission",
    "Turbo",
    "Vehicle",
    "synthesize_torque_curve",
]

#: Longest car name and description, in characters. [-]
MAX_NAME_LENGTH = 100
MAX_DESCRIPTION_LENGTH = 500


# --- chassis and aero ---------------------------------------------------------------------


class Chassis(_Model):
    """Geometry and mass distribution of the body.

    Attributes
    ----------
    wheelbase : float
        Distance between the axles. [m]
    cg_height : float
        Height of the centre of gravity above the ground. [m]
    weight_dist_front : float
        Static share of the weight on the front axle, in (0, 1). [-]
    track_front, track_rear : float
        Distance between the tyre centres of an axle. [m]
    width : float
        Overall width of the car, wheels included (for racing-line margins). [m]
    roll_stiffness_front : float or None
        Share of the lateral load transfer taken by the front axle, in (0, 1); None means
        ``weight_dist_front``, or, for a car with a ``suspension``, the share its springs,
        bars and roll centres give (then this must not be set). [-]
    yaw_inertia : float or None
        Moment of inertia about the vertical axis through the centre of gravity, for models
        with yaw dynamics (the load-transfer model of ``mintime``); None means not given.
        [kg m^2]
    steer_max : float or None
        Largest road-wheel steering angle, for models that steer (the load-transfer model of
        ``mintime``); None means no limit. [rad]
    """

    wheelbase: Annotated[float, QuantityField("m", ge=0.5, le=6.0, **_LENGTH_HINTS)]
    cg_height: Annotated[float, QuantityField("m", ge=0.05, le=2.0, **_LENGTH_HINTS)]
    weight_dist_front: Annotated[float, QuantityField("1", gt=0, lt=1, hints=("%",))]
    track_front: Annotated[float, QuantityField("m", ge=0.3, le=3.0, **_LENGTH_HINTS)]
    track_rear: Annotated[float, QuantityField("m", ge=0.3, le=3.0, **_LENGTH_HINTS)]
    width: Annotated[float, QuantityField("m", ge=0.3, le=3.5, **_LENGTH_HINTS)]
    roll_stiffness_front: Annotated[float | None, QuantityField("1", gt=0, lt=1, hints=("%",))] = (
        None
    )
    yaw_inertia: Annotated[float | None, QuantityField("kg*m^2", gt=0, le=1e6)] = None
    steer_max: Annotated[float | None, QuantityField("rad", gt=0, le=1.5)] = None

    @model_validator(mode="after")
    def _check(self) -> "Chassis":
        track = max(self.track_front, self.track_rear)
        if self.width < track:
            raise _fail(
                f"= {_num(self.width)} m is less than the track ({_num(track)} m); width is the "
                "overall width of the car, wheels included",
                key="width",
            )
        return self

    @property
    def cg_to_front(self) -> float:
        """Distance from the centre of gravity to the front axle, ``L (1 - w_front)``. [m]"""
        return self.wheelbase * (1.0 - self.weight_dist_front)

    @property
    def cg_to_rear(self) -> float:
        """Distance from the centre of gravity to the rear axle, ``L w_front``. [m]"""
        return self.wheelbase * self.weight_dist_front

    @property
    def lateral_transfer_front(self) -> float:
        """Share of lateral load transfer on the front axle (resolved default). [-]"""
        if self.roll_stiffness_front is None:
            return self.weight_dist_front
        return self.roll_stiffness_front


class Aero(_Model):
    """Aerodynamic coefficients, as areas (coefficient times frontal area).

    Attributes
    ----------
    drag_area : float
        Cd*A, >= 0. [m^2]
    lift_area : float, default 0
        Cl*A with positive = downforce (negative for a car that lifts). [m^2]
    balance_front : float, default 0.5
        Share of the downforce on the front axle, in [0, 1]. [-]
    air_density : float, default 1.225
        Air density (ISA sea level by default). [kg/m^3]
    """

    drag_area: Annotated[float, QuantityField("m^2", ge=0, le=10)]
    lift_area: Annotated[float, QuantityField("m^2", ge=-5, le=20)] = 0.0
    balance_front: Annotated[float, QuantityField("1", ge=0, le=1, hints=("%",))] = 0.5
    air_density: Annotated[float, QuantityField("kg/m^3", ge=0.5, le=1.5)] = 1.225

    def drag(self, speed):
        """Drag force (:func:`lapsim.vehicle.aero.drag_force`) at ``speed`` [m/s]; [N]."""
        from lapsim.vehicle.aero import drag_force

        return drag_force(np.asarray(speed, dtype=float), self.drag_area, self.air_density)

    def downforce(self, speed):
        """Downforce (:func:`lapsim.vehicle.aero.downforce`), negative = lift; [N]."""
        from lapsim.vehicle.aero import downforce

        return downforce(np.asarray(speed, dtype=float), self.lift_area, self.air_density)


# --- tyres -------------------------------------------------------------------------------


class MagicFormula(_Model):
    """Shape of the lateral tyre force against slip angle, Pacejka's Magic Formula.

    ``Fy = D sin(C atan(B a - E (B a - atan(B a))))`` with slip angle ``a`` [rad] and the peak
    ``D = mu_lat(Fz) Fz`` from :class:`Tire` (load sensitivity included), so
    ``D = mu Fz (1 + eps Fz / Fz0)`` in the notation of Christ et al. (2019). Used by models
    with tyre slip (the load-transfer model of ``mintime``), not by the lap simulation.

    Attributes
    ----------
    B : float
        Stiffness factor. [-]
    C : float
        Shape factor. [-]
    E : float
        Curvature factor, <= 1. [-]

    References
    ----------
    H. B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., 2012, ch. 4.

    >>> MagicFormula(B=10, C=2.5, E=1.0).C
    2.5
    """

    B: Annotated[float, QuantityField("1", gt=0, le=100)]
    C: Annotated[float, QuantityField("1", gt=0, le=5)]
    E: Annotated[float, QuantityField("1", ge=-20, le=1)]


class Tire(_Model):
    """Tyre friction and geometry (one model for all four tyres).

    Friction per tyre: ``mu = mu_ref * (1 + load_sensitivity * (Fz / load_ref - 1))``, times the
    grip factor of ``grip_surface`` at the set pressure and the road speed. The longitudinal
    friction may have a load sensitivity of its own (``load_sensitivity_long``).

    Attributes
    ----------
    radius : float
        Loaded rolling radius. [m]
    mu_long, mu_lat : float
        Peak friction coefficients at the reference load, pressure and speed. [-]
    load_ref : float
        Reference vertical load per tyre. [N]
    load_sensitivity : float, default 0
        Relative change of mu per relative change of load, typically -0.1 .. 0. [-]
    load_sensitivity_long : float or None, default None
        The same for ``mu_long`` alone; None means ``load_sensitivity``. Some tyre models keep
        the longitudinal friction constant while the lateral peak falls with load (TUM's
        research car: its Kamm circle is ``mu Fz``, its Magic-Formula peak
        ``mu Fz (1 + eps Fz / Fz0)``). [-]
    rolling_resistance : float, default 0.015
        Rolling-resistance coefficient. [-]
    pressure : float
        Tyre pressure used for this run: all four tyres, or the front ones when
        ``pressure_rear`` is set. [Pa]
    pressure_rear : float or None
        The rear tyres' pressure, for per-axle pressures; None means ``pressure``. [Pa]
    grip_surface : PolynomialGripSurface or TableGripSurface or None
        Grip factor over pressure and speed; None means 1. [-]
    magic_formula : MagicFormula or None
        Lateral force against slip angle, for models with tyre slip; None means not given.
    """

    radius: Annotated[float, QuantityField("m", ge=0.1, le=1.0, **_LENGTH_HINTS)]
    mu_long: Annotated[float, QuantityField("1", gt=0, le=4)]
    mu_lat: Annotated[float, QuantityField("1", gt=0, le=4)]
    load_ref: Annotated[float, QuantityField("N", ge=10, le=50e3)]
    load_sensitivity: Annotated[float, QuantityField("1", ge=-1, le=1)] = 0.0
    load_sensitivity_long: Annotated[float, QuantityField("1", ge=-1, le=1)] | None = None
    rolling_resistance: Annotated[float, QuantityField("1", ge=0, le=0.1)] = 0.015
    pressure: Annotated[float, QuantityField("Pa", ge=20e3, le=1e6, **_PRESSURE)]
    pressure_rear: Annotated[float | None, QuantityField("Pa", ge=20e3, le=1e6, **_PRESSURE)] = None
    grip_surface: GripSurface | None = None
    magic_formula: MagicFormula | None = None

    @model_validator(mode="after")
    def _check(self) -> "Tire":
        surface = self.grip_surface
        if surface is not None:
            lo, hi = surface.pressure_range
            for key in ("pressure", "pressure_rear"):
                value = getattr(self, key)
                if value is not None and not lo - 1e-9 * hi <= value <= hi * (1 + 1e-9):
                    raise _fail(
                        f"= {_pressures(value)} is outside the grip surface's valid range "
                        f"{_pressure_range(surface.pressure_range)}",
                        key=key,
                    )
        return self

    @property
    def per_axle(self) -> bool:
        """Whether the rear tyres have a pressure of their own (``pressure_rear``)."""
        return self.pressure_rear is not None

    def axle_pressure(self, rear: bool = False) -> float:
        """The front (or, with ``rear``, the rear) tyres' pressure. [Pa]"""
        if rear and self.pressure_rear is not None:
            return self.pressure_rear
        return self.pressure

    def grip_factor(self, speed, rear: bool = False):
        """Grip factor [-] of the front (or, with ``rear``, the rear) tyres at their pressure and
        a road ``speed`` [m/s]; 1.0 without a surface."""
        if self.grip_surface is None:
            return 1.0 if np.ndim(speed) == 0 else np.ones(np.shape(speed))
        return self.grip_surface.factor(self.axle_pressure(rear), speed)

    @property
    def load_sensitivity_longitudinal(self) -> float:
        """The load sensitivity of ``mu_long``: ``load_sensitivity_long`` if set. [-]"""
        own = self.load_sensitivity_long
        return self.load_sensitivity if own is None else own

    def load_factor(self, load, longitudinal: bool = False):
        """Load-sensitivity factor (:func:`lapsim.vehicle.tire.load_factor`) [-] of a tyre
        ``load`` [N], with the lateral sensitivity or, if ``longitudinal``, the longitudinal
        one; floored as the lap simulation floors it
        (:data:`lapsim.vehicle.tire.LOAD_FACTOR_MIN`).
        """
        from lapsim.vehicle.tire import LOAD_FACTOR_MIN, load_factor

        sens = self.load_sensitivity_longitudinal if longitudinal else self.load_sensitivity
        factor = load_factor(np.asarray(load, dtype=float), self.load_ref, sens)
        return np.maximum(factor, LOAD_FACTOR_MIN)


# --- brakes --------------------------------------------------------------------------------


class Brakes(_Model):
    """Braking capability: give exactly one of ``max_force`` and ``max_decel``.

    Attributes
    ----------
    max_force : float or None
        Largest total braking force the brake system can apply. [N]
    max_decel : float or None
        Largest deceleration the brake system can produce. [m/s^2]
    bias_front : float
        Share of the braking force on the front axle, in (0, 1). [-]
    """

    max_force: Annotated[float | None, QuantityField("N", ge=100, le=1e6)] = None
    max_decel: Annotated[float | None, QuantityField("m/s^2", gt=0, le=100)] = None
    bias_front: Annotated[float, QuantityField("1", gt=0, lt=1, hints=("%",))]

    @model_validator(mode="after")
    def _check(self) -> "Brakes":
        if (self.max_force is None) == (self.max_decel is None):
            which = "both" if self.max_force is not None else "neither"
            raise _fail(f"needs exactly one of max_force [N] and max_decel [m/s^2], got {which}")
        return self

    def decel_limit(self, mass: float) -> float:
        """Brake-system deceleration limit for a mass [kg]; returns [m/s^2]."""
        if self.max_decel is not None:
            return self.max_decel
        assert self.max_force is not None  # exactly one of the two (_check)
        return self.max_force / mass


# --- the car -------------------------------------------------------------------------------


class Vehicle(_Model):
    """A complete car, SI units throughout.

    Attributes
    ----------
    name : str
        Display name: printable text on one line, at most 100 characters.
    description : str
        One-line description and provenance, at most 500 characters.
    mass : float
        Total mass with driver. [kg]
    chassis, aero, tire, engine, transmission, brakes
        The parts; see their classes.
    suspension : Suspension or None
        Springs, bars, roll centres and travel (:mod:`lapsim.vehicle.suspension`); None: a
        rigid body whose lateral load transfer is shared by ``chassis.roll_stiffness_front``.
    """

    name: Annotated[str, TextField(MAX_NAME_LENGTH)]
    description: Annotated[str, TextField(MAX_DESCRIPTION_LENGTH)] = ""
    mass: Annotated[float, QuantityField("kg", ge=30, le=10e3, hints=("lb",))]
    chassis: Chassis
    aero: Aero
    tire: Tire
    engine: Engine
    transmission: Transmission
    brakes: Brakes
    suspension: Suspension | None = None

    @field_validator("name")
    @classmethod
    def _named(cls, name: str) -> str:
        if not name.strip():
            raise _fail("must not be empty")
        return name

    @model_validator(mode="after")
    def _check(self) -> "Vehicle":
        launch = self.transmission.launch_speed
        engine = self.engine
        if launch is not None and not engine.idle_speed <= launch <= engine.rev_limit:
            raise _fail(
                f"= {format_quantity(launch, 'rpm', digits=5)} must be between idle_speed and "
                f"rev_limit ({format_quantity(engine.idle_speed, 'rpm', digits=5)} to "
                f"{format_quantity(engine.rev_limit, 'rpm', digits=5)})",
                key="transmission.launch_speed",
            )
        if self.suspension is not None:
            if self.chassis.roll_stiffness_front is not None:
                raise _fail(
                    f"= {_num(self.chassis.roll_stiffness_front)} must not be set on a car with "
                    "a [suspension]: its springs, bars and roll centres set the split",
                    key="chassis.roll_stiffness_front",
                )
            from lapsim.vehicle.params import GRAVITY
            from lapsim.vehicle.suspension import check_roll

            problem = check_roll(self, GRAVITY)
            if problem is not None:
                raise _fail(problem, key="suspension")
        return self

    @property
    def overall_ratios(self) -> np.ndarray:
        """Engine-to-wheel ratio of each gear: gear * primary * final drive. [-]"""
        return self.transmission.overall_ratios

    @property
    def launch_speed(self) -> float:
        """Engine speed for standing starts (resolved default 1.5 * idle). [rad/s]"""
        launch = self.transmission.launch_speed
        if launch is None:
            return min(1.5 * self.engine.idle_speed, self.engine.rev_limit)
        return launch

    @property
    def top_speed(self) -> float:
        """Road speed at the rev limit in top gear. [m/s]"""
        return self.engine.rev_limit * self.tire.radius / float(self.overall_ratios[-1])

    @property
    def brake_force_max(self) -> float:
        """Largest force of the brake system: ``max_force``, or ``mass * max_decel``. [N]"""
        if self.brakes.max_force is not None:
            return self.brakes.max_force
        return self.mass * self.brake_decel_max

    @property
    def brake_decel_max(self) -> float:
        """Brake-system deceleration limit of this car. [m/s^2]"""
        return self.brakes.decel_limit(self.mass)
