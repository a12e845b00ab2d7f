"""Numeric car parameters by their dotted path, and steps to change them by.

A parameter is a numeric field of :class:`lapsim.vehicle.config.Vehicle` named as in a vehicle
file or ``--set`` (``engine.rev_limit``, ``mass``, ``aero.drag_area``), or one of the
:data:`COMPOSITES`, which scale several fields at once (``engine.power`` scales the torque
curve). :func:`with_value` gives the car with a parameter changed, validated as a loaded car is
(a rev limit below idle is an error naming the field), so that every value derived from it
(launch speed, brake force, top speed, ...) follows.

A step is written as on the command line: ``+100rpm`` or ``-5 kg`` (absolute, in any unit of
the field's dimension; a bare number is SI) or ``+1%`` (relative to the car's own value).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from lapsim.errors import ConfigError
from lapsim.units import format_quantity, to_si
from lapsim.vehicle.config import Vehicle

#: Parameters that scale several fields by one factor: name -> (description, fields scaled).
#: A relative step only (they have no unit of their own).
COMPOSITES: dict[str, tuple[str, tuple[str, ...]]] = {
    "engine.power": (
        "engine power: the whole torque curve scaled",
        ("engine.torque_curve.torque",),
    ),
    "engine.response": (
        "throttle response: every time constant of the torque build-up scaled (the throttle "
        "lag, and a turbo's boost build-up spooled and at idle)",
        (
            "engine.throttle_time_constant",
            "engine.turbo.time_constant",
            "engine.turbo.time_constant_idle",
        ),
    ),
    "tire.friction": (
        "tire friction: longitudinal and lateral coefficients scaled",
        ("tire.mu_long", "tire.mu_lat"),
    ),
}

#: Steps that make any car strictly more capable (issue 9's monotonicity property): each must
#: never make a lap slower on the same gears.
IMPROVEMENTS: tuple[tuple[str, str], ...] = (
    ("engine.rev_limit", "+100rpm"),
    ("engine.power", "+1%"),
    ("mass", "-1%"),
    ("transmission.shift_time", "-10%"),
    ("tire.friction", "+1%"),
    ("aero.drag_area", "-1%"),
)

_STEP = re.compile(r"^\s*([+-])\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*(.*?)\s*$")


@dataclass(frozen=True)
class Step:
    """A change of a parameter: ``amount`` in SI (absolute) or as a fraction (relative)."""

    text: str  # as written, e.g. "+100rpm"
    amount: float  # [SI unit of the field] or [-] when relative
    relative: bool

    def new_value(self, base: float, sign: float = 1.0) -> float:
        """The value one step from ``base`` (``sign`` -1: one step back)."""
        if self.relative:
            return base * (1.0 + sign * self.amount)
        return base + sign * self.amount


@dataclass(frozen=True)
class Parameter:
    """A numeric car parameter: its dotted ``path``, SI ``unit`` and ``display`` unit."""

    path: str
    unit: str
    display: str
    description: str

    @property
    def composite(self) -> bool:
        return self.path in COMPOSITES

    def value(self, vehicle: Vehicle) -> float:
        """The car's value [SI]; a composite's is 1 (the scale of its fields)."""
        if self.composite:
            return 1.0
        value = _get(vehicle.model_dump(), self.path)
        if value is None:
            raise ConfigError(
                f"{self.path}: not set on {vehicle.name} (it takes a default that depends on "
                "other fields); set it first with --set, then vary it"
            )
        return float(value)

    def show(self, value_si: float) -> str:
        """A value for people, in the display unit."""
        if self.composite:
            return f"x{value_si:.6g}"
        return format_quantity(value_si, self.display)

    def parse_step(self, text: str, where: str = "--param") -> Step:
        """A step as written (``+100rpm``, ``-1%``, ``+0.02``); errors name ``where``."""
        match = _STEP.match(text)
        if match is None:
            raise ConfigError(
                f"{where} {self.path}={text!r}: expected a signed step such as +100rpm, -5kg or +1%"
            )
        sign = 1.0 if match.group(1) == "+" else -1.0
        number, unit = float(match.group(2)), match.group(3)
        if unit == "%":
            amount, relative = sign * number / 100.0, True
        elif self.composite:
            raise ConfigError(
                f"{where} {self.path}={text!r}: {self.path} is a scale ({self.description}); "
                "give its step in %, e.g. +1%"
            )
        else:
            magnitude = to_si(
                f"{number} {unit}" if unit else number, self.unit, where=f"{where} {self.path}"
            )
            amount, relative = sign * magnitude, False
        if amount == 0.0 or not math.isfinite(amount):
            raise ConfigError(f"{where} {self.path}={text!r}: a step must be finite and not zero")
        return Step(text.strip(), amount, relative)


def parameter(path: str, where: str = "--param") -> Parameter:
    """The numeric car parameter at a dotted ``path``; an unknown or non-numeric path is an
    error that lists what is there."""
    if path in COMPOSITES:
        return Parameter(path, "1", "1", COMPOSITES[path][0])
    model: Any = Vehicle
    parts = path.split(".")
    for k, part in enumerate(parts):
        fields = getattr(model, "model_fields", None)
        if fields is None or part not in fields:
            here = ".".join(parts[:k]) or "the car"
            names = sorted(fields) if fields else []
            numeric = [n for n in names if _unit_of(model, n) is not None or _is_model(model, n)]
            listed = ", ".join(numeric) if numeric else "(no fields)"
            extra = ", ".join(sorted(COMPOSITES)) if k == 0 else ""
            raise ConfigError(
                f"{where} {path}: {here} has no field {part!r}; expected one of {listed}"
                + (f", or one of the scales {extra}" if extra else "")
            )
        if k == len(parts) - 1:
            unit = _unit_of(model, part)
            info = fields[part]
            shape = (
                (info.json_schema_extra or {}).get("shape")
                if isinstance(info.json_schema_extra, dict)
                else None
            )
            if unit is None or shape != "scalar":
                raise ConfigError(f"{where} {path}: not a numeric field (a single number)")
            extra = info.json_schema_extra
            display = str(extra.get("display_unit") or unit) if isinstance(extra, dict) else unit
            return Parameter(path, unit, display, info.description or path)
        model = _submodel(fields[part].annotation)
        if model is None:
            raise ConfigError(f"{where} {path}: {'.'.join(parts[: k + 1])} has no fields")
    raise ConfigError(f"{where}: empty parameter path")


def editable(vehicle: Vehicle) -> dict[str, Any]:
    """The car's fields as a dict to change and validate again (``Vehicle.model_validate``):
    a synthesized torque curve keeps only its peaks, so that it is made again up to a new rev
    limit as loading the car does."""
    data = vehicle.model_dump()
    curve = data["engine"]["torque_curve"]
    if curve.get("synthesize"):
        for key in ("speed", "torque", "note"):
            curve.pop(key, None)
    return data


def with_value(vehicle: Vehicle, param: Parameter, value: float, where: str = "") -> Vehicle:
    """The car with ``param`` set to ``value`` [SI; a composite's scale], validated."""
    return with_values(vehicle, [(param, value)], where)


def with_values(
    vehicle: Vehicle, changes: Sequence[tuple[Parameter, float]], where: str = ""
) -> Vehicle:
    """The car with each ``(param, value)`` of ``changes`` set [SI; a composite's scale],
    validated once, all together."""
    data = editable(vehicle)
    for param, value in changes:
        _apply(data, param, value)
    try:
        return Vehicle.model_validate(data)
    except ConfigError:
        raise
    except Exception as exc:  # pydantic's ValidationError, said on one line
        shown = ", ".join(f"{p.path} = {p.show(v)}" for p, v in changes)
        raise ConfigError(
            f"{where + ': ' if where else ''}{shown} makes an invalid car: "
            + "; ".join(_messages(exc))
        ) from None


def _apply(data: dict[str, Any], param: Parameter, value: float) -> None:
    """Set ``param`` to ``value`` in a car's fields (:func:`editable`)."""
    if param.composite:
        for field in COMPOSITES[param.path][1]:
            old = _get(data, field) if _has(data, field) else None
            if old is None:
                continue
            if isinstance(old, (list, tuple)):
                _set(data, field, [x * value for x in old])
            else:
                _set(data, field, old * value)
        if param.path == "engine.power":
            synth = data["engine"]["torque_curve"].get("synthesize")
            if synth:  # the curve is a synthesis: scale its peaks too, so it stays one
                for key in ("peak_power", "peak_torque"):
                    synth[key] = synth[key] * value
    else:
        _set(data, param.path, value)


def _messages(exc: Exception) -> list[str]:
    errors = getattr(exc, "errors", None)
    if not callable(errors):
        return [str(exc)]
    out = []
    for err in errors():
        loc = ".".join(str(x) for x in err.get("loc", ()) if x != "__root__")
        ctx = err.get("ctx")
        key = ctx.get("key") if isinstance(ctx, dict) else ""
        if key:  # lapsim's own checks name the field inside the model (quantity._fail)
            loc = f"{loc}.{key}" if loc else str(key)
        msg = str(err.get("msg", ""))
        out.append((f"{loc} {msg}" if msg.startswith("= ") else f"{loc}: {msg}") if loc else msg)
    return out


def _get(data: dict[str, Any], path: str) -> Any:
    node: Any = data
    for part in path.split("."):
        node = node[part]
    return node


def _has(data: dict[str, Any], path: str) -> bool:
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def _set(data: dict[str, Any], path: str, value: Any) -> None:
    parts = path.split(".")
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def _submodel(annotation: Any) -> Any:
    """The pydantic model a field holds (also inside ``X | None``), or None."""
    if hasattr(annotation, "model_fields"):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        if hasattr(arg, "model_fields"):
            return arg
    return None


def _is_model(model: Any, name: str) -> bool:
    return _submodel(model.model_fields[name].annotation) is not None


def _unit_of(model: Any, name: str) -> str | None:
    extra = model.model_fields[name].json_schema_extra
    if isinstance(extra, dict) and extra.get("shape") == "scalar":
        return str(extra.get("unit"))
    return None
