"""Write a :class:`~lapsim.vehicle.config.Vehicle` back as TOML that
:func:`lapsim.io.vehicle_files.load_vehicle` reads back equal (re-exported there).

>>> from lapsim.io.vehicle_files import load_vehicle
>>> car = load_vehicle("fsae")
>>> 'mass = "335 kg"' in dump_vehicle_toml(car)
True
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel

from lapsim.units import exact_number, format_exact, format_quantity
from lapsim.vehicle.config import TorqueCurve, Vehicle

__all__ = ["dump_vehicle_toml"]


def dump_vehicle_toml(vehicle: Vehicle) -> str:
    """Write the fully resolved vehicle as TOML that :func:`load_vehicle` reads back equal.

    Every key is written (keys that are not set appear as comments), each quantity as a string
    in a convenient unit (rpm for engine speeds, psi for pressures, kW for power) with the SI
    value in a comment; quantities in kg*m^2 and rad are written as bare SI numbers, so that
    reading the file back needs no unit parser. Numbers are written with the fewest digits
    that convert back to the identical float, so the round trip is exact.

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    str
        TOML text.
    """
    lines = [
        f"# {vehicle.name}: vehicle file written by lapsim (dump_vehicle_toml).",
        "# Quantities are strings with units; the SI value lapsim uses follows in a comment.",
        "",
    ]
    _emit(vehicle, "", lines)
    return "\n".join(lines) + "\n"


def _number(x: float, unit: str = "1", si_unit: str = "1") -> str:
    text = exact_number(x, unit, si_unit=si_unit)
    return text if text is not None else repr(float(x))


# Display units tried for each SI unit, preferred first; the one needing the fewest digits
# for an exact round trip is written ("305 hp" rather than "227.43846083259243 kW").
_DISPLAY_CHOICES = {
    "kg": ("kg", "lb"),
    "m": ("m", "mm", "in"),
    "N": ("N", "kN", "lbf"),
    "Pa": ("psi", "kPa", "bar"),
    "m/s": ("m/s", "km/h", "mph"),
    "rad/s": ("rpm",),
    "N*m": ("N*m", "lbf*ft"),
    "W": ("kW", "hp", "PS"),
    "s": ("s", "ms"),
    "m/s^2": ("m/s^2", "g0"),
}


# SI units that :func:`lapsim.units.to_si` reads only through pint (slow to import): values in
# them are written as bare SI numbers, with the unit in the comment, so that loading a file
# lapsim wrote never needs pint.
_BARE_SI = ("kg*m^2", "rad")


def _digits(text: str) -> int:
    return len(text.lstrip("-").replace(".", "").strip("0")) or 1


def _quantity_texts(values: Sequence[float], unit: str, display: str) -> list[str]:
    """Each value as an exact string with a unit, all in the display unit needing fewest digits."""
    best: tuple[int, list[str]] | None = None
    for rank, choice in enumerate(dict.fromkeys((display, *_DISPLAY_CHOICES.get(unit, ())))):
        found = [exact_number(x, choice, si_unit=unit) for x in values]
        numbers = [n for n in found if n is not None]
        if len(numbers) < len(found):
            continue
        cost = sum(_digits(n) for n in numbers) + (2 if rank else 0)  # favour the usual unit
        if best is None or cost < best[0]:
            best = (cost, [f"{n} {choice}" for n in numbers])
    if best is None:
        return [format_exact(x, display, si_unit=unit) for x in values]
    return best[1]


def _render(value: Any, info: Any) -> tuple[str, str]:
    """(TOML value, comment) of one field value."""
    extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else None
    if isinstance(value, bool):
        return ("true" if value else "false"), ""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False), ""
    if extra is None:
        return repr(value), ""
    unit, display, shape = extra["unit"], extra["display_unit"], extra["shape"]
    if shape == "matrix":
        rows = ("[" + ", ".join(_number(c) for c in row) + "]" for row in value)
        return "[" + ", ".join(rows) + "]", ""
    items = [value] if shape == "scalar" else list(value)
    if unit == "1":
        texts, comment = [_number(x) for x in items], ""
    elif unit in _BARE_SI:
        texts = [_number(x) for x in items]
        comment = ", ".join(f"{x!r}" for x in items) + f" {unit}"
    else:
        texts = [json.dumps(t) for t in _quantity_texts(items, unit, display)]
        comment = ", ".join(f"{x!r}" for x in items) + f" {unit}"
        if all(t.endswith(f' {unit}"') for t in texts):
            comment = ""
    text = texts[0] if shape == "scalar" else "[" + ", ".join(texts) + "]"
    return text, comment


def _line(key: str, value: str, comment: str) -> str:
    line = f"{key} = {value}"
    return f"{line}  # = {comment}" if comment else line


def _emit(model: BaseModel, prefix: str, lines: list[str]) -> None:
    tables: list[tuple[str, BaseModel]] = []
    if isinstance(model, TorqueCurve):
        _emit_torque_curve(model, lines)
        if model.synthesize is not None:
            tables.append(("synthesize", model.synthesize))
    else:
        fields = type(model).model_fields
        for name in sorted(fields, key=lambda n: n != "kind"):  # a union's tag first
            info = fields[name]
            key = info.alias or name
            value = getattr(model, name)
            if isinstance(value, BaseModel):
                tables.append((key, value))
            elif value is None:
                lines.append(f"# {key}: not set")
            else:
                lines.append(_line(key, *_render(value, info)))
    for key, sub in tables:
        lines.extend(["", f"[{prefix}{key}]"])
        _emit(sub, f"{prefix}{key}.", lines)


def _emit_torque_curve(curve: TorqueCurve, lines: list[str]) -> None:
    lines.append(f"synthetic = {'true' if curve.synthetic else 'false'}")
    lines.append(f"note = {json.dumps(curve.note, ensure_ascii=False)}")
    speed, torque = curve.speed, curve.torque
    assert speed is not None and torque is not None  # an Engine's curve: resolved
    pairs = list(zip(speed, torque, strict=True))
    if curve.synthesize is not None:
        lines.append("# resolved table (rpm: N*m), rebuilt from [synthesize] on load:")
        cells = [f"{format_quantity(w, 'rpm', digits=5).split()[0]}: {t:.1f}" for w, t in pairs]
        for start in range(0, len(cells), 8):
            lines.append("#   " + ", ".join(cells[start : start + 8]))
        return
    for key, name, unit, si_unit, values in (
        ("speed_unit", "speed", "rpm", "rad/s", speed),
        ("torque_unit", "torque", "N*m", "N*m", torque),
    ):
        found = [exact_number(x, unit, si_unit=si_unit) for x in values]
        numbers = [n for n in found if n is not None]
        if len(numbers) == len(found):  # bare numbers in the table's unit
            lines.append(f"{key} = {json.dumps(unit)}")
            lines.append(f"{name} = [" + ", ".join(numbers) + "]")
        else:  # some value has no exact decimal in that unit: write each with its unit
            texts = [json.dumps(format_exact(x, unit, si_unit=si_unit)) for x in values]
            lines.append(f"{name} = [" + ", ".join(texts) + "]")
