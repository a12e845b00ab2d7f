"""Validated vehicle description: frozen pydantic models, SI inside.

Every physical field is declared with its SI unit by :func:`Quantity`. On load a field accepts a
bare number (taken as SI) or a string with a unit (``"7000 rpm"``, ``"20.7 psi"``); each field
also carries a plausible range, and a bare number out of range gets a hint about the unit that
was probably meant::

    engine.rev_limit must be between 100 and 3000 rad/s (about 955 to 28600 rpm), got 7100;
    write '7100 rpm' for rpm

Error messages raised here name the field relative to its model; :mod:`lapsim.io.vehicle_files`
turns a pydantic ``ValidationError`` into one :class:`~lapsim.errors.ConfigError` that names the
file and the full dotted key.

>>> tire = Tire(radius=0.3, mu_long=1.1, mu_lat=1.0, load_ref=4000, pressure="32 psi")
>>> round(tire.pressure)
220632
"""

import logging
import math
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field
from pydantic import field_validator, model_validator
from pydantic_core import PydanticCustomError

from lapsim.errors import ConfigError
from lapsim.units import describe_dimension, format_quantity, is_bare_number, to_si, unit_factor

__all__ = [
    "Quantity", "QuantityList", "QuantityPair", "Vehicle", "Chassis", "Aero", "Tire",
    "GripSurface", "PolynomialGripSurface", "TableGripSurface", "MagicFormula", "Engine",
    "TorqueCurve", "TorqueSynthesis", "Transmission", "Brakes", "synthesize_torque_curve",
]

_log = logging.getLogger(__name__)

GRIP_FACTOR_FLOOR = 0.1  # lowest grip factor a surface may return [-]


def _fail(message: str, key: str = "") -> PydanticCustomError:
    """An error for pydantic; ``key`` extends the location (e.g. "pressure" inside Tire)."""
    return PydanticCustomError("lapsim", "{message}", {"message": message, "key": key})


def _num(x: float) -> str:
    """A number for messages: up to 6 significant digits, no exponent for ordinary sizes."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    text = f"{x:.6g}"
    return text


def _about(x: float) -> str:
    """A number rounded to 3 significant digits, for "about ... rpm"."""
    if x == 0 or not math.isfinite(x):
        return _num(x)
    digits = 2 - int(math.floor(math.log10(abs(x))))
    return _num(float(round(x, digits)))


_HINT_NAMES = {"%": "percent", "ms": "milliseconds", "mm": "millimetres", "in": "inches"}


class _QuantitySpec:
    """Unit, range and unit hints of one physical field; validates one input value."""

    def __init__(self, unit, gt, ge, lt, le, display, hints):
        self.unit = unit
        self.low, self.low_open = (gt, True) if gt is not None else (ge, False)
        self.high, self.high_open = (lt, True) if lt is not None else (le, False)
        self.display = display or unit
        self.hints = tuple(hints)

    def in_range(self, x: float) -> bool:
        if self.low is not None and (x <= self.low if self.low_open else x < self.low):
            return False
        if self.high is not None and (x >= self.high if self.high_open else x > self.high):
            return False
        return True

    def unit_text(self) -> str:
        return "" if self.unit == "1" else f" {self.unit}"

    def range_text(self) -> str:
        lo, hi, u = self.low, self.high, self.unit_text()
        if lo is not None and hi is not None and not (self.low_open or self.high_open):
            text = f"between {_num(lo)} and {_num(hi)}{u}"
        else:
            parts = []
            if lo is not None:
                parts.append(f"{'>' if self.low_open else '>='} {_num(lo)}")
            if hi is not None:
                parts.append(f"{'<' if self.high_open else '<='} {_num(hi)}")
            text = " and ".join(parts) + u
        if self.display != self.unit and lo is not None and hi is not None:
            lo_d = _about(lo / unit_factor(self.display, self.unit))
            hi_d = _about(hi / unit_factor(self.display, self.unit))
            text += f" (about {lo_d} to {hi_d} {self.display})"
        return text

    def __call__(self, value: Any, allow_none: bool = False) -> float | None:
        if value is None and allow_none:
            return None
        try:
            x = to_si(value, self.unit, where="")
        except ConfigError as exc:
            raise _fail(str(exc)) from None
        if self.in_range(x):
            return x
        shown = repr(value) if isinstance(value, str) else _num(float(value))
        message = f"must be {self.range_text()}, got {shown}"
        if not is_bare_number(value):
            message += f" (= {_num(x)}{self.unit_text()})"
        else:
            for hint in self.hints:
                if self.in_range(x * unit_factor(hint, self.unit)):
                    bare = str(value).strip()
                    name = _HINT_NAMES.get(hint, hint)
                    message += f"; write '{bare} {hint}' for {name}"
                    break
        raise _fail(message)


def _extra(spec: _QuantitySpec, shape: str, description: str | None) -> Any:
    return Field(
        description=description,
        json_schema_extra={"unit": spec.unit, "display_unit": spec.display, "shape": shape},
    )


def Quantity(  # noqa: N802  (used like a type)
    unit: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    display: str | None = None,
    hints: Sequence[str] = (),
    optional: bool = False,
    description: str | None = None,
) -> Any:
    """Annotated float type of a physical field stored in the SI unit ``unit``.

    Parameters
    ----------
    unit : str
        SI unit of the stored value (``"1"`` for dimensionless).
    gt, ge, lt, le : float, optional
        Plausible range in SI (exclusive or inclusive bounds).
    display : str, optional
        Unit used to show the value to people (files written by lapsim, range hints), e.g.
        ``"rpm"`` for ``"rad/s"``.
    hints : sequence of str
        Units suggested when a bare number is out of range but would be in range in that unit.
    optional : bool, default False
        Accept None (field "not set").
    description : str, optional
        Field description for the JSON schema.

    Returns
    -------
    typing.Annotated
        ``Annotated[float, BeforeValidator(...), Field(json_schema_extra={"unit": unit, ...})]``.
    """
    spec = _QuantitySpec(unit, gt, ge, lt, le, display, hints)
    if optional:
        return Annotated[
            float | None, BeforeValidator(lambda v: spec(v, True)), _extra(spec, "scalar", description)
        ]
    return Annotated[float, BeforeValidator(spec), _extra(spec, "scalar", description)]


def _spec(unit: str, gt=None, ge=None, lt=None, le=None, display=None, hints=()) -> _QuantitySpec:
    return _QuantitySpec(unit, gt, ge, lt, le, display, hints)


def QuantityList(unit: str, *, optional: bool = False, description: str | None = None,  # noqa: N802
                 **bounds: Any) -> Any:
    """Annotated tuple-of-floats type, a list of values in ``unit``.

    ``bounds`` are the keywords of :func:`Quantity` (``gt``, ``ge``, ``lt``, ``le``,
    ``display``, ``hints``) and apply to every item.
    """
    spec = _spec(unit, **bounds)
    item = Annotated[float, BeforeValidator(spec)]
    base = tuple[item, ...] | None if optional else tuple[item, ...]
    return Annotated[base, _extra(spec, "list", description)]


def _ordered_pair(pair: tuple[float, float]) -> tuple[float, float]:
    if not pair[0] < pair[1]:
        raise _fail(f"must be [low, high] with low < high, got [{_num(pair[0])}, {_num(pair[1])}]")
    return pair


def QuantityPair(unit: str, *, description: str | None = None, **bounds: Any) -> Any:  # noqa: N802
    """Annotated ``(low, high)`` type in ``unit`` with low < high; ``bounds`` as in :func:`Quantity`."""
    spec = _spec(unit, **bounds)
    item = Annotated[float, BeforeValidator(spec)]
    return Annotated[
        tuple[item, item], AfterValidator(_ordered_pair), _extra(spec, "pair", description)
    ]


_Fraction = _QuantitySpec("1", None, None, None, None, None, ())
_Matrix = Annotated[
    tuple[tuple[Annotated[float, BeforeValidator(_Fraction)], ...], ...],
    Field(json_schema_extra={"unit": "1", "display_unit": "1", "shape": "matrix"}),
]
_Ratio = Quantity("1", gt=0, le=50)

# Common ranges: speeds of rotation in rpm for people, pressures in psi.
_ROTATION = {"display": "rpm", "hints": ("rpm",)}
_PRESSURE = {"display": "psi", "hints": ("psi", "bar", "kPa")}
_LENGTH_HINTS = {"hints": ("mm", "in")}


def _strictly_increasing(values: Sequence[float]) -> bool:
    return all(b > a for a, b in zip(values, values[1:], strict=False))


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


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
        ``weight_dist_front``. [-]
    yaw_inertia : float or None
        Moment of inertia about the vertical axis through the centre of gravity, for models
        with yaw dynamics (the load-transfer model of ``mintime``); None means not given.
        [kg m^2]
    steer_max : float or None
        Largest road-wheel steering angle, for models that steer (the load-transfer model of
        ``mintime``); None means no limit. [rad]
    """

    wheelbase: Quantity("m", ge=0.5, le=6.0, **_LENGTH_HINTS)
    cg_height: Quantity("m", ge=0.05, le=2.0, **_LENGTH_HINTS)
    weight_dist_front: Quantity("1", gt=0, lt=1, hints=("%",))
    track_front: Quantity("m", ge=0.3, le=3.0, **_LENGTH_HINTS)
    track_rear: Quantity("m", ge=0.3, le=3.0, **_LENGTH_HINTS)
    width: Quantity("m", ge=0.3, le=3.5, **_LENGTH_HINTS)
    roll_stiffness_front: Quantity("1", gt=0, lt=1, hints=("%",), optional=True) = None
    yaw_inertia: Quantity("kg*m^2", gt=0, le=1e6, optional=True) = None
    steer_max: Quantity("rad", gt=0, le=1.5, optional=True) = None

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

    drag_area: Quantity("m^2", ge=0, le=10)
    lift_area: Quantity("m^2", ge=-5, le=20) = 0.0
    balance_front: Quantity("1", ge=0, le=1, hints=("%",)) = 0.5
    air_density: Quantity("kg/m^3", ge=0.5, le=1.5) = 1.225

    def drag(self, speed):
        """Drag force 0.5 rho CdA v^2. ``speed`` in [m/s]; returns [N]."""
        return 0.5 * self.air_density * self.drag_area * np.square(speed)

    def downforce(self, speed):
        """Downforce 0.5 rho ClA v^2 (negative = lift). ``speed`` in [m/s]; returns [N]."""
        return 0.5 * self.air_density * self.lift_area * np.square(speed)


# --- tyres -------------------------------------------------------------------------------


class _GripSurfaceBase(_Model):
    """Shared checks and clamping of the grip response surfaces."""

    pressure_range: QuantityPair("Pa", ge=20e3, le=1e6, **_PRESSURE)
    speed_range: QuantityPair("m/s", ge=0, le=200)

    def _clamped_inputs(self, pressure, speed):
        p = np.asarray(pressure, dtype=float)
        lo, hi = self.pressure_range
        tol = 1e-9 * hi
        if np.any(p < lo - tol) or np.any(p > hi + tol):
            raise ConfigError(
                f"tyre pressure {_pressures(float(np.min(p)))} is outside the grip surface's "
                f"valid range {_pressure_range(self.pressure_range)}"
            )
        v = np.clip(np.asarray(speed, dtype=float), *self.speed_range)
        return np.clip(p, lo, hi), v

    def _raw(self, p, v):  # pragma: no cover - overridden
        raise NotImplementedError

    def factor(self, pressure, speed):
        """Grip factor at a pressure and speed (1.0 at the reference), floored at 0.1.

        Parameters
        ----------
        pressure : float or ndarray
            Tyre pressure, inside ``pressure_range`` (else ConfigError). [Pa]
        speed : float or ndarray
            Road speed; clamped to ``speed_range``. [m/s]

        Returns
        -------
        float or ndarray
            Factor multiplying the friction coefficients, broadcast over the inputs. [-]
        """
        p, v = self._clamped_inputs(pressure, speed)
        f = np.maximum(self._raw(p, v), GRIP_FACTOR_FLOOR)
        return float(f) if f.ndim == 0 else f

    def _check_positive(self) -> None:
        p = np.linspace(*self.pressure_range, 41)[:, None]
        v = np.linspace(*self.speed_range, 41)[None, :]
        raw = self._raw(p, v)
        i, j = np.unravel_index(int(np.argmin(raw)), raw.shape)
        if raw[i, j] <= 0:
            raise _fail(
                f"must stay > 0 over pressure_range and speed_range, but it is {raw[i, j]:.3g} "
                f"at {_pressures(float(p[i, 0]))} and {v[0, j]:.3g} m/s"
            )


def _pressures(p: float) -> str:
    return f"{format_quantity(p, 'psi', digits=4)} ({format_quantity(p, 'kPa', digits=4)})"


def _pressure_range(r: tuple[float, float]) -> str:
    lo = format_quantity(r[0], "psi", digits=4).split()[0]
    return f"{lo}-{format_quantity(r[1], 'psi', digits=4)}"


class PolynomialGripSurface(_GripSurfaceBase):
    """Grip factor as a polynomial in relative pressure and speed.

    ``f(p, v) = sum_ij c[i][j] x^i y^j`` with ``x = (p - pressure_ref) / pressure_ref`` and
    ``y = (v - speed_ref) / speed_ref``; ``c[0][0] = 1`` makes the factor 1 at the reference.

    Attributes
    ----------
    kind : "polynomial"
    pressure_ref : float
        Reference pressure. [Pa]
    speed_ref : float
        Reference speed, > 0. [m/s]
    coefficients : tuple of tuple of float
        ``c[i][j]``, rows by power of x. [-]
    pressure_range : (float, float)
        Declared valid pressure range. [Pa]
    speed_range : (float, float)
        Declared valid speed range; speeds outside are clamped. [m/s]

    >>> s = PolynomialGripSurface(pressure_ref="33 psi", speed_ref=20,
    ...     coefficients=[[1.0, -0.02], [0.0], [-0.64]],
    ...     pressure_range=["17 psi", "35 psi"], speed_range=[0, 70])
    >>> round(s.factor(s.pressure_ref, 20.0), 6)
    1.0
    """

    kind: Literal["polynomial"] = "polynomial"
    pressure_ref: Quantity("Pa", ge=20e3, le=1e6, **_PRESSURE)
    speed_ref: Quantity("m/s", gt=0, le=200)
    coefficients: _Matrix

    @model_validator(mode="after")
    def _check(self) -> "PolynomialGripSurface":
        if not self.coefficients or not all(self.coefficients):
            raise _fail("must be a non-empty list of non-empty rows, e.g. [[1.0]]", "coefficients")
        if self.coefficients[0][0] != 1.0:
            _log.warning("grip surface c[0][0] = %s: the factor is not 1 at the reference",
                         self.coefficients[0][0])
        self._check_positive()
        return self

    def _raw(self, p, v):
        x = (p - self.pressure_ref) / self.pressure_ref
        y = (v - self.speed_ref) / self.speed_ref
        total = np.zeros(np.broadcast(x, y).shape)
        for i, row in enumerate(self.coefficients):
            for j, c in enumerate(row):
                if c:
                    total = total + c * x**i * y**j
        return total


class TableGripSurface(_GripSurfaceBase):
    """Grip factor tabulated over pressure and speed, interpolated bilinearly.

    Attributes
    ----------
    kind : "table"
    pressure : tuple of float
        Strictly increasing pressures of the rows. [Pa]
    speed : tuple of float
        Strictly increasing speeds of the columns. [m/s]
    factors : tuple of tuple of float
        ``len(pressure) x len(speed)`` factors, all > 0. The key is ``factor`` in files; the
        attribute is ``factors`` because :meth:`factor` evaluates the surface. [-]
    pressure_range, speed_range : (float, float)
        Declared valid ranges, inside the table. [Pa], [m/s]
    """

    kind: Literal["table"] = "table"
    pressure: QuantityList("Pa", ge=20e3, le=1e6, **_PRESSURE)
    speed: QuantityList("m/s", ge=0, le=200)
    factors: _Matrix = Field(alias="factor")

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    @model_validator(mode="after")
    def _check(self) -> "TableGripSurface":
        for key, values in (("pressure", self.pressure), ("speed", self.speed)):
            if len(values) < 2 or not _strictly_increasing(values):
                raise _fail("must have at least 2 strictly increasing values", key)
        shape = (len(self.pressure), len(self.speed))
        if len(self.factors) != shape[0] or any(len(r) != shape[1] for r in self.factors):
            raise _fail(f"must have {shape[0]} rows (pressures) of {shape[1]} values (speeds)",
                        "factor")
        if min(min(r) for r in self.factors) <= 0:
            raise _fail("must be > 0 everywhere", "factor")
        for key, (lo, hi), axis in (("pressure_range", self.pressure_range, self.pressure),
                                    ("speed_range", self.speed_range, self.speed)):
            if lo < axis[0] or hi > axis[-1]:
                raise _fail("must lie inside the table (no extrapolation)", key)
        return self

    def _raw(self, p, v):
        table = np.asarray(self.factors)
        ps, vs = np.asarray(self.pressure), np.asarray(self.speed)
        p, v = np.broadcast_arrays(p, v)
        i = np.clip(np.searchsorted(ps, p) - 1, 0, len(ps) - 2)
        j = np.clip(np.searchsorted(vs, v) - 1, 0, len(vs) - 2)
        tp = (p - ps[i]) / (ps[i + 1] - ps[i])
        tv = (v - vs[j]) / (vs[j + 1] - vs[j])
        return ((1 - tp) * (1 - tv) * table[i, j] + tp * (1 - tv) * table[i + 1, j]
                + (1 - tp) * tv * table[i, j + 1] + tp * tv * table[i + 1, j + 1])


GripSurface = Annotated[PolynomialGripSurface | TableGripSurface, Field(discriminator="kind")]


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

    B: Quantity("1", gt=0, le=100)
    C: Quantity("1", gt=0, le=5)
    E: Quantity("1", ge=-20, le=1)


class Tire(_Model):
    """Tyre friction and geometry (one model for all four tyres).

    Friction per tyre: ``mu = mu_ref * (1 + load_sensitivity * (Fz / load_ref - 1))``, times the
    grip factor of ``grip_surface`` at the set pressure and the road speed.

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
    rolling_resistance : float, default 0.015
        Rolling-resistance coefficient. [-]
    pressure : float
        Tyre pressure used for this run. [Pa]
    grip_surface : PolynomialGripSurface or TableGripSurface or None
        Grip factor over pressure and speed; None means 1. [-]
    magic_formula : MagicFormula or None
        Lateral force against slip angle, for models with tyre slip; None means not given.
    """

    radius: Quantity("m", ge=0.1, le=1.0, **_LENGTH_HINTS)
    mu_long: Quantity("1", gt=0, le=4)
    mu_lat: Quantity("1", gt=0, le=4)
    load_ref: Quantity("N", ge=10, le=50e3)
    load_sensitivity: Quantity("1", ge=-1, le=1) = 0.0
    rolling_resistance: Quantity("1", ge=0, le=0.1) = 0.015
    pressure: Quantity("Pa", ge=20e3, le=1e6, **_PRESSURE)
    grip_surface: GripSurface | None = None
    magic_formula: MagicFormula | None = None

    @model_validator(mode="after")
    def _check(self) -> "Tire":
        surface = self.grip_surface
        if surface is not None:
            lo, hi = surface.pressure_range
            if not lo - 1e-9 * hi <= self.pressure <= hi * (1 + 1e-9):
                raise _fail(
                    f"= {_pressures(self.pressure)} is outside the grip surface's valid range "
                    f"{_pressure_range(surface.pressure_range)}",
                    key="pressure",
                )
        return self

    def grip_factor(self, speed):
        """Grip factor [-] at the set pressure and a road ``speed`` [m/s]; 1.0 without a surface."""
        if self.grip_surface is None:
            return 1.0 if np.ndim(speed) == 0 else np.ones(np.shape(speed))
        return self.grip_surface.factor(self.pressure, speed)

    def load_factor(self, load):
        """Load-sensitivity factor ``1 + s (Fz/load_ref - 1)`` [-] for a tyre ``load`` [N].

        Floored at 0.1 so that friction never vanishes at very high loads.
        """
        factor = 1.0 + self.load_sensitivity * (np.asarray(load) / self.load_ref - 1.0)
        return np.maximum(factor, GRIP_FACTOR_FLOOR)


# --- engine --------------------------------------------------------------------------------


class TorqueSynthesis(_Model):
    """Published peaks from which a smooth full-load torque curve is synthesized.

    Attributes
    ----------
    peak_power : float
        Published peak power. [W]
    peak_power_speed : float
        Engine speed of the peak power. [rad/s]
    peak_torque : float
        Published peak torque. [N m]
    peak_torque_speed : float
        Engine speed of the peak torque, < ``peak_power_speed``. [rad/s]
    idle_torque_fraction : float, default 0.65
        Torque at idle as a share of the peak torque. [-]
    """

    peak_power: Quantity("W", ge=1e3, le=5e6, display="kW", hints=("kW", "hp"))
    peak_power_speed: Quantity("rad/s", ge=30, le=3000, **_ROTATION)
    peak_torque: Quantity("N*m", gt=0, le=20e3)
    peak_torque_speed: Quantity("rad/s", ge=30, le=3000, **_ROTATION)
    idle_torque_fraction: Quantity("1", gt=0, le=1, hints=("%",)) = 0.65


class TorqueCurve(_Model):
    """Full-load engine torque against engine speed (interpolated linearly).

    In a file: either a table ``speed = [...]``, ``torque = [...]`` (items are SI numbers or
    strings with units; ``speed_unit = "rpm"`` / ``torque_unit = "lbf*ft"`` give the unit of
    bare numbers in that table), or ``[engine.torque_curve.synthesize]`` with published peaks.
    The resolved table is stored either way.

    Attributes
    ----------
    speed : tuple of float
        Strictly increasing engine speeds. [rad/s]
    torque : tuple of float
        Torque at each speed, >= 0. [N m]
    synthetic : bool
        True when the curve is not a measurement.
    note : str
        Provenance of the curve.
    synthesize : TorqueSynthesis or None
        The peaks a synthetic curve was built from.
    """

    speed: QuantityList("rad/s", ge=0, le=3000, optional=True, **_ROTATION) = None
    torque: QuantityList("N*m", ge=0, le=20e3, optional=True) = None
    synthetic: bool = False
    note: str = ""
    synthesize: TorqueSynthesis | None = None

    INPUT_KEYS: ClassVar[tuple[str, ...]] = ("speed_unit", "torque_unit")  # file-only keys

    @model_validator(mode="before")
    @classmethod
    def _apply_unit_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        for key, name, si in (("speed_unit", "speed", "rad/s"), ("torque_unit", "torque", "N*m")):
            if key not in data:
                continue
            unit = data.pop(key)
            try:
                if not isinstance(unit, str):
                    raise ValueError
                unit_factor(unit, si)
            except ValueError:
                raise _fail(
                    f"must be the unit of {describe_dimension(si)}, got {unit!r}", key
                ) from None
            items = data.get(name)
            if isinstance(items, (list, tuple)):
                data[name] = [f"{x} {unit}" if is_bare_number(x) else x for x in items]
        if data.get("synthesize") is not None:
            if data.get("synthetic") is False:
                raise _fail("cannot be false for a synthesized curve", "synthetic")
            data["synthetic"] = True
        return data

    @model_validator(mode="after")
    def _check(self) -> "TorqueCurve":
        if self.speed is None and self.torque is None:
            if self.synthesize is None:
                raise _fail("needs a table (speed and torque) or a [synthesize] request")
            return self
        if self.speed is None and self.synthesize is not None:
            return self  # torque values for the synthesized speeds: resolved by Engine
        if self.speed is None or self.torque is None:
            raise _fail("needs both speed and torque lists", "torque" if self.torque is None
                        else "speed")
        if len(self.speed) != len(self.torque):
            raise _fail(f"has {len(self.speed)} speeds but {len(self.torque)} torques")
        if len(self.speed) < 2 or not _strictly_increasing(self.speed):
            raise _fail("must have at least 2 strictly increasing speeds", "speed")
        return self

    def torque_at(self, speed):
        """Full-load torque [N m] at engine ``speed`` [rad/s]; end values held outside."""
        return np.interp(speed, self.speed, self.torque)


def synthesize_torque_curve(
    spec: TorqueSynthesis, idle_speed: float, rev_limit: float, *, step: float = math.pi * 10 / 3
) -> tuple[np.ndarray, np.ndarray, str]:
    """Build a smooth full-load torque table that reproduces published peaks exactly.

    Shape (an assumption, not a measurement): from idle the torque rises as a parabola from
    ``idle_torque_fraction * peak_torque`` to the peak torque with zero slope; it then falls
    monotonically so that the power reaches ``peak_power`` at ``peak_power_speed`` with zero
    slope (power-law or cubic Hermite fall); past the power peak the power falls
    quadratically, continuing the curvature, by at most half at the rev limit.

    Parameters
    ----------
    spec : TorqueSynthesis
        Published peaks.
    idle_speed : float
        First speed of the table. [rad/s]
    rev_limit : float
        Last speed of the table, >= ``peak_power_speed``. [rad/s]
    step : float, optional
        Largest spacing of the table (100 rpm by default). [rad/s]

    Returns
    -------
    speed : ndarray
        [rad/s]
    torque : ndarray
        [N m]
    note : str
        Provenance text for :attr:`TorqueCurve.note`.

    Raises
    ------
    ValueError
        If the peaks are inconsistent (e.g. the power at the torque peak exceeds the peak power).
    """
    w_i, w_r = idle_speed, rev_limit
    w_t, w_p = spec.peak_torque_speed, spec.peak_power_speed
    t_max, p_max = spec.peak_torque, spec.peak_power
    t_p = p_max / w_p
    rpm = lambda w: format_quantity(w, "rpm", digits=5)  # noqa: E731
    if not w_i < w_t < w_p <= w_r:
        raise ValueError(
            f"needs idle_speed < peak_torque_speed < peak_power_speed <= rev_limit, got "
            f"{rpm(w_i)}, {rpm(w_t)}, {rpm(w_p)}, {rpm(w_r)}"
        )
    if not t_p < t_max:
        raise ValueError(
            f"peak_power at peak_power_speed means {t_p:.1f} N*m there, not less than "
            f"peak_torque {t_max:.1f} N*m"
        )
    if not t_max * w_t < p_max:
        raise ValueError(
            f"the power at the peak torque ({t_max * w_t / 1e3:.1f} kW) is not below peak_power "
            f"({p_max / 1e3:.1f} kW)"
        )
    drop, h = t_max - t_p, w_p - w_t
    k = t_p * h / (w_p * drop)  # end slope of the normalized fall, g'(1)
    if k > 3.0:
        g = lambda u: u**k  # noqa: E731
        g2_end = k * (k - 1.0)
    else:  # cubic Hermite with g'(0) = 0, g'(1) = k: monotone for k <= 3
        g = lambda u: 3 * u**2 - 2 * u**3 + k * (u**3 - u**2)  # noqa: E731
        g2_end = 4.0 * k - 6.0
    curvature = 2.0 * t_p / w_p + w_p * drop * g2_end / h**2  # -d2P/dw2 at the power peak
    span = w_r - w_p
    if span > 0 and (curvature <= 0 or 0.5 * curvature * span**2 > 0.5 * p_max):
        curvature = p_max / span**2 if curvature > 0 else 0.2 * p_max / span**2

    def grid(a: float, b: float) -> np.ndarray:
        n = max(2, math.ceil((b - a) / step - 1e-9))
        return np.linspace(a, b, n + 1)

    w1, w2 = grid(w_i, w_t), grid(w_t, w_p)
    t1 = t_max * (1.0 - (1.0 - spec.idle_torque_fraction) * ((w_t - w1) / (w_t - w_i)) ** 2)
    t2 = t_max - drop * g((w2 - w_t) / h)
    t2[-1] = t_p
    speed, torque = [w1, w2[1:]], [t1, t2[1:]]
    if span > 0:
        w3 = grid(w_p, w_r)[1:]
        speed.append(w3)
        torque.append((p_max - 0.5 * curvature * (w3 - w_p) ** 2) / w3)
    speed_a, torque_a = np.concatenate(speed), np.concatenate(torque)
    power = speed_a * torque_a
    i_p = int(np.argmax(power))
    if (abs(speed_a[i_p] - w_p) > 0.01 * w_p or abs(power[i_p] - p_max) > 0.01 * p_max
            or abs(torque_a.max() - t_max) > 0.01 * t_max):
        raise ValueError("cannot build a smooth curve through these peaks; check them")
    note = (
        f"synthesized by lapsim from published peaks {format_quantity(p_max, 'kW', digits=4)} "
        f"({format_quantity(p_max, 'hp', digits=4)}) at {rpm(w_p)} and "
        f"{format_quantity(t_max, 'N*m', digits=4)} "
        f"({format_quantity(t_max, 'lbf*ft', digits=4)}) at {rpm(w_t)}; the shape between "
        "them is an assumption, not a measurement"
    )
    return speed_a, torque_a, note


def _peak_power(speed: Sequence[float], torque: Sequence[float], limit: float) -> tuple[float, float]:
    """Peak of speed * torque(speed) for linear torque interpolation up to ``limit``."""
    w = np.asarray(speed, dtype=float)
    t = np.asarray(torque, dtype=float)
    inside = w < limit
    t_lim = float(np.interp(limit, w, t))
    w = np.append(w[inside], limit)
    t = np.append(t[inside], t_lim)
    best = (float(w[0] * t[0]), float(w[0]))
    for w0, w1, t0, t1 in zip(w[:-1], w[1:], t[:-1], t[1:], strict=True):
        candidates = [w1]
        slope = (t1 - t0) / (w1 - w0)
        if slope < 0:
            w_star = 0.5 * (w0 - t0 / slope)  # d/dw [w (t0 + slope (w - w0))] = 0
            if w0 < w_star < w1:
                candidates.append(w_star)
        for c in candidates:
            p = c * (t0 + slope * (c - w0))
            if p > best[0]:
                best = (float(p), float(c))
    return best


class Engine(_Model):
    """Internal-combustion engine at full load.

    Attributes
    ----------
    torque_curve : TorqueCurve
        Full-load torque; must reach ``rev_limit``.
    idle_speed : float
        Idle speed. [rad/s]
    rev_limit : float
        Rev limit, > ``idle_speed``. [rad/s]
    throttle_time_constant : float, default 0.05
        First-order lag of the delivered torque. [s]
    """

    torque_curve: TorqueCurve
    idle_speed: Quantity("rad/s", ge=30, le=2000, **_ROTATION)
    rev_limit: Quantity("rad/s", ge=100, le=3000, **_ROTATION)
    throttle_time_constant: Quantity("s", ge=0, le=2, hints=("ms",)) = 0.05

    @model_validator(mode="after")
    def _check(self) -> "Engine":
        if not self.idle_speed < self.rev_limit:
            raise _fail(
                f"= {format_quantity(self.rev_limit, 'rpm', digits=5)} must be above idle_speed "
                f"({format_quantity(self.idle_speed, 'rpm', digits=5)})", key="rev_limit"
            )
        curve = self.torque_curve
        if curve.synthesize is not None:
            resolved = self._resolve_synthesis(curve)
            if resolved is not curve:
                object.__setattr__(self, "torque_curve", resolved)  # frozen: set once, here
        top = self.torque_curve.speed[-1]
        if top < self.rev_limit * (1 - 1e-12):
            raise _fail(
                f"ends at {format_quantity(top, 'rpm', digits=5)}, below rev_limit "
                f"{format_quantity(self.rev_limit, 'rpm', digits=5)}; extend the table to the "
                "rev limit", key="torque_curve.speed"
            )
        return self

    def _resolve_synthesis(self, curve: TorqueCurve) -> TorqueCurve:
        """The curve with its table filled in from ``curve.synthesize``.

        An explicit table given with the request wins (e.g. an override of
        ``engine.torque_curve.torque``; torque alone keeps the synthesized speeds). The request
        is kept only while the table still matches it, so ``model_dump`` round-trips.
        """
        try:
            speed, torque, note = synthesize_torque_curve(
                curve.synthesize, self.idle_speed, self.rev_limit)
        except ValueError as exc:
            raise _fail(str(exc), "torque_curve.synthesize") from None
        if curve.speed is None and curve.torque is None:
            return curve.model_copy(update={
                "speed": tuple(float(x) for x in speed),
                "torque": tuple(float(x) for x in torque), "note": curve.note or note})
        if curve.speed is None:
            if len(curve.torque) != len(speed):
                raise _fail(f"has {len(curve.torque)} values, but the synthesized table has "
                            f"{len(speed)} speeds", "torque_curve.torque")
            curve = curve.model_copy(update={"speed": tuple(float(x) for x in speed)})
        same = len(curve.speed) == len(speed) and np.allclose(
            curve.speed, speed, rtol=1e-9, atol=0) and np.allclose(
            curve.torque, torque, rtol=1e-9, atol=1e-12)
        if same:
            return curve if curve.note else curve.model_copy(update={"note": note})
        edited = f"{curve.note or note}; table edited after synthesis"
        return curve.model_copy(update={"synthesize": None, "note": edited})

    def torque(self, speed):
        """Full-load torque at an engine speed. ``speed`` [rad/s]; returns [N m]."""
        return self.torque_curve.torque_at(speed)

    @property
    def power_peak(self) -> float:
        """Peak power up to the rev limit. [W]"""
        return _peak_power(self.torque_curve.speed, self.torque_curve.torque, self.rev_limit)[0]

    @property
    def power_peak_speed(self) -> float:
        """Engine speed of the peak power. [rad/s]"""
        return _peak_power(self.torque_curve.speed, self.torque_curve.torque, self.rev_limit)[1]


# --- driveline and brakes -----------------------------------------------------------------


class Transmission(_Model):
    """Gearbox and final drive.

    Attributes
    ----------
    gear_ratios : tuple of float
        Gearbox ratios, 1st first, strictly decreasing, > 0. [-]
    primary_ratio : float, default 1
        Primary reduction (crank to gearbox), e.g. on motorcycle engines. [-]
    final_drive : float
        Final-drive ratio. [-]
    efficiency : float, default 0.9
        Driveline efficiency, in (0, 1]. [-]
    shift_time : float, default 0.1
        Time without drive torque during a shift. [s]
    driven_axle : "front", "rear" or "all"
    launch_speed : float or None
        Clutch-slip engine speed for standing starts; None means 1.5 * idle. [rad/s]
    """

    gear_ratios: QuantityList("1", gt=0, le=20)
    primary_ratio: _Ratio = 1.0
    final_drive: _Ratio
    efficiency: Quantity("1", gt=0, le=1, hints=("%",)) = 0.9
    shift_time: Quantity("s", ge=0, le=2, hints=("ms",)) = 0.1
    driven_axle: Literal["front", "rear", "all"]
    launch_speed: Quantity("rad/s", ge=30, le=3000, optional=True, **_ROTATION) = None

    @field_validator("gear_ratios")
    @classmethod
    def _decreasing(cls, ratios: tuple[float, ...]) -> tuple[float, ...]:
        if not ratios:
            raise _fail("must list at least one gear ratio")
        if not all(b < a for a, b in zip(ratios, ratios[1:], strict=False)):
            shown = ", ".join(_num(r) for r in ratios)
            raise _fail(f"must be strictly decreasing (1st gear first), got [{shown}]")
        return ratios

    @property
    def overall_ratios(self) -> np.ndarray:
        """Engine-to-wheel ratio of each gear: gear * primary * final drive. [-]"""
        return np.asarray(self.gear_ratios) * self.primary_ratio * self.final_drive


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

    max_force: Quantity("N", ge=100, le=1e6, optional=True) = None
    max_decel: Quantity("m/s^2", gt=0, le=100, optional=True) = None
    bias_front: Quantity("1", gt=0, lt=1, hints=("%",))

    @model_validator(mode="after")
    def _check(self) -> "Brakes":
        if (self.max_force is None) == (self.max_decel is None):
            which = "both" if self.max_force is not None else "neither"
            raise _fail(f"needs exactly one of max_force [N] and max_decel [m/s^2], got {which}")
        return self

    def decel_limit(self, mass: float) -> float:
        """Brake-system deceleration limit for a mass [kg]; returns [m/s^2]."""
        return self.max_decel if self.max_decel is not None else self.max_force / mass


# --- the car -------------------------------------------------------------------------------


class Vehicle(_Model):
    """A complete car, SI units throughout.

    Attributes
    ----------
    name : str
        Display name.
    description : str
        One-line description and provenance.
    mass : float
        Total mass with driver. [kg]
    chassis, aero, tire, engine, transmission, brakes
        The parts; see their classes.
    """

    name: str
    description: str = ""
    mass: Quantity("kg", ge=30, le=10e3, hints=("lb",))
    chassis: Chassis
    aero: Aero
    tire: Tire
    engine: Engine
    transmission: Transmission
    brakes: Brakes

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
    def brake_decel_max(self) -> float:
        """Brake-system deceleration limit of this car. [m/s^2]"""
        return self.brakes.decel_limit(self.mass)
