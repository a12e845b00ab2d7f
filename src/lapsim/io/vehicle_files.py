"""Vehicle TOML files: load (with overrides), list the bundled presets, write back
(:func:`dump_vehicle_toml`, in :mod:`lapsim.io.vehicle_dump`).

A vehicle file is TOML whose tables mirror :class:`lapsim.vehicle.config.Vehicle`; values may
carry units (``rev_limit = "7000 rpm"``), bare numbers are SI. Bundled presets live in
``lapsim/data/vehicles/`` and are found by name, case-insensitively.

Every problem becomes one :class:`~lapsim.errors.ConfigError` naming the file, the dotted key,
the value and what was expected, e.g.::

    engine.rev_limit must be between 100 and 3000 rad/s (about 955 to 28600 rpm), got 7100;
    write '7100 rpm' for rpm (car.toml)

>>> car = load_vehicle("fsae", ["mass=340kg", "tire.pressure=11psi"])
>>> car.mass
340.0
"""

from __future__ import annotations

import re
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lapsim.errors import ConfigError
from lapsim.io.text import MAX_TOML_BYTES, read_text_file
from lapsim.units import describe_dimension

if TYPE_CHECKING:  # imported where used: finding a file (or not) stays quick
    from pydantic import BaseModel, ValidationError

    from lapsim.vehicle.config import Vehicle

__all__ = [
    "VehicleInfo",
    "check_vehicle",
    "dump_vehicle_toml",
    "list_vehicles",
    "load_vehicle",
    "preset_names",
]


def dump_vehicle_toml(vehicle: Vehicle) -> str:
    """The car's full resolved file (:func:`lapsim.io.vehicle_dump.dump_vehicle_toml`)."""
    from lapsim.io.vehicle_dump import dump_vehicle_toml as dump

    return dump(vehicle)


@dataclass(frozen=True, slots=True)
class VehicleInfo:
    """Summary of a bundled preset.

    Attributes
    ----------
    name : str
        Preset name to pass to :func:`load_vehicle`, e.g. ``"fsae"``.
    title : str
        The vehicle's display name.
    description : str
        One-line description.
    mass : float
        Mass with driver. [kg]
    power_peak : float
        Peak engine power. [W]
    power_peak_speed : float
        Engine speed of the peak power. [rad/s]
    """

    name: str
    title: str
    description: str
    mass: float
    power_peak: float
    power_peak_speed: float


# --- finding and reading files ---------------------------------------------------------------


def _preset_dir() -> Any:
    return resources.files("lapsim").joinpath("data", "vehicles")


def _presets() -> dict[str, Any]:
    return {
        entry.name[: -len(".toml")].lower(): entry
        for entry in _preset_dir().iterdir()
        if entry.name.endswith(".toml")
    }


def preset_names() -> list[str]:
    """Names of the bundled vehicle presets, sorted.

    >>> "fsae" in preset_names()
    True
    """
    return sorted(_presets())


def _looks_like_path(text: str) -> bool:
    return "/" in text or "\\" in text or text.lower().endswith(".toml")


def preset_name(name_or_path: str | Path) -> str | None:
    """The bundled preset that ``name_or_path`` names (case-insensitive, not a path), or None.

    >>> preset_name(" FSAE "), preset_name("fsae.toml")
    ('fsae', None)
    """
    if isinstance(name_or_path, Path):
        return None
    text = str(name_or_path).strip()
    if _looks_like_path(text) or text.lower() not in _presets():
        return None
    return text.lower()


def _read_source(name_or_path: str | Path) -> tuple[str, str]:
    """Return (text, label) of a preset or a file."""
    preset = preset_name(name_or_path)
    if preset is not None:
        entry = _presets()[preset]
        return entry.read_text(encoding="utf-8"), entry.name
    if not isinstance(name_or_path, Path):
        text = str(name_or_path).strip()
        if not _looks_like_path(text) and not Path(text).is_file():
            raise ConfigError(
                f"unknown vehicle {text!r}: neither a file nor a bundled preset "
                f"({', '.join(preset_names())})"
            )
        name_or_path = Path(text)
    label = str(name_or_path)
    if not name_or_path.exists():
        raise ConfigError(
            f"{label}: vehicle file not found (bundled presets: {', '.join(preset_names())})"
        )
    _, text = read_text_file(
        name_or_path, max_bytes=MAX_TOML_BYTES, kind="vehicle file", error=ConfigError, label=label
    )
    return text, label


_TOML_POSITION = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


#: Deepest nesting of tables and lists in a vehicle file (the schema needs 4). [-]
MAX_TOML_DEPTH = 8


def _depth_error(data: Any, label: str) -> ConfigError | None:
    """An error if ``data`` nests deeper than MAX_TOML_DEPTH (walked without recursion)."""
    stack = [(data, 0, "")]
    while stack:
        node, depth, key = stack.pop()
        if depth > MAX_TOML_DEPTH:
            where = f" at {key}" if key else ""
            return ConfigError(
                f"{label}: tables and lists nested more than {MAX_TOML_DEPTH} "
                f"levels deep{where}; a vehicle file needs 4"
            )
        if isinstance(node, dict):
            stack.extend((v, depth + 1, f"{key}.{k}" if key else str(k)) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, depth + 1, key) for v in node)
    return None


def _parse_toml(text: str, label: str) -> dict[str, Any]:
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise ConfigError(
            f"{label}: tables or lists nested too deeply to read; a vehicle file needs 4 levels"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        match = _TOML_POSITION.search(message)
        if match:
            reason = message[: match.start()]
            where = f"line {match.group(1)}, column {match.group(2)}"
        else:
            reason, where = message.replace(" (at end of document)", ""), "the end of the file"
        raise ConfigError(f"{label}: invalid TOML at {where}: {reason}") from None
    error = _depth_error(data, label)
    if error is not None:
        raise error
    return data


# --- the schema, walked by key ---------------------------------------------------------------


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models a field annotation can hold (through Annotated, Optional, unions)."""
    from pydantic import BaseModel

    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _models_in(typing.get_args(annotation)[0])
    if origin is typing.Union or origin is types.UnionType:
        return [m for arg in typing.get_args(annotation) for m in _models_in(arg)]
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return []


def _fields(model: type[BaseModel]) -> dict[str, tuple[str, Any]]:
    """File key -> (attribute name, FieldInfo) of a model."""
    return {(info.alias or name): (name, info) for name, info in model.model_fields.items()}


def _valid_keys(models: Sequence[type[BaseModel]]) -> list[str]:
    keys: list[str] = []
    for model in models:
        names = sorted(_fields(model), key=lambda k: k != "kind")  # a union's tag first
        for key in [*names, *getattr(model, "INPUT_KEYS", ())]:
            if key not in keys:
                keys.append(key)
    return keys


def _pick(models: list[type[BaseModel]], tag: Any) -> list[type[BaseModel]]:
    """Narrow a discriminated union to the member whose ``kind`` is ``tag``."""
    if len(models) < 2:
        return models
    chosen = [
        m for m in models if "kind" in m.model_fields and m.model_fields["kind"].default == tag
    ]
    return chosen or models


def _walk(loc: Sequence[Any]) -> tuple[str, list[type[BaseModel]], Any]:
    """Dotted key of an error location, the models at its end and the last FieldInfo."""
    from lapsim.vehicle.config import Vehicle

    models: list[type[BaseModel]] = [Vehicle]
    text, info = "", None
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
            continue
        if len(models) > 1 and all(part not in _fields(m) for m in models):
            models = _pick(models, part)  # a discriminator tag inside the location
            if len(models) == 1:
                continue
        field = next((_fields(m)[part] for m in models if part in _fields(m)), None)
        text = f"{text}.{part}" if text else str(part)
        if field is None:
            models, info = [], None
        else:
            info = field[1]
            models = _models_in(info.annotation)
    return text, models, info


# --- pydantic errors -> one ConfigError ------------------------------------------------------


def _short(value: Any) -> str:
    if isinstance(value, (list, tuple, dict)) and len(value) > 20:
        return f"a {type(value).__name__} of {len(value)} items"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _short_text(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _describe_error(error: Mapping[str, Any]) -> tuple[str, str]:
    """(dotted key, message) of one pydantic error."""
    kind, loc, ctx = error["type"], list(error["loc"]), error.get("ctx") or {}
    if kind == "lapsim" and ctx.get("key"):
        loc += ctx["key"].split(".")
    key, models, info = _walk(loc)
    value = error.get("input")
    if kind == "lapsim":
        message = ctx["message"]
    elif kind == "extra_forbidden":
        parent = key.rpartition(".")[0]
        _, parent_models, _ = _walk(loc[:-1])
        where = f"[{parent}]" if parent else "the top level"
        valid = ", ".join(_valid_keys(parent_models))
        return key, f"is not a known key; valid keys in {where}: {valid}"
    elif kind == "missing":
        if models:
            message = f"is missing: add a [{key}] table"
        elif info is not None and isinstance(info.json_schema_extra, dict):
            unit = info.json_schema_extra["unit"]
            message = f"is missing: expected {describe_dimension(unit)}"
        else:
            message = "is missing"
    elif kind == "union_tag_invalid":
        return f"{key}.kind", f"must be one of {ctx['expected_tags']}, got {ctx['tag']!r}"
    elif kind == "union_tag_not_found":
        tags = "', '".join(str(m.model_fields["kind"].default) for m in models)
        return f"{key}.kind", f"is missing: expected one of '{tags}'"
    elif kind == "literal_error":
        message = f"must be {ctx['expected']}, got {_short(value)}"
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        message = f"must be a table ([{key}] or {{ ... }}), got {_short(value)}"
    elif kind in ("tuple_type", "list_type"):
        message = f"must be a list such as [1, 2], got {_short(value)}"
    elif kind in ("too_long", "too_short"):
        message = f"has the wrong number of items: {error['msg'].lower()}"
    elif kind == "string_type":
        message = f"must be a string in quotes, got {_short(value)}"
    elif kind in ("bool_type", "bool_parsing"):
        message = f"must be true or false, got {_short(value)}"
    else:
        message = f"{error['msg'][:1].lower()}{error['msg'][1:]}, got {_short(value)}"
    return key, message


_PREDICATES = ("must ", "is ", "= ", "needs ", "has ", "does ", "ends ", "cannot ", "contains ")


def _join(key: str, message: str) -> str:
    """'engine.rev_limit must be ...' for predicates, 'key: message' otherwise."""
    if not key:
        return message
    return f"{key} {message}" if message.startswith(_PREDICATES) else f"{key}: {message}"


#: Most problems listed in one error message (the rest are counted). [-]
MAX_LISTED_ERRORS = 5


def _config_error(exc: ValidationError, label: str, overridden: Mapping[str, str]) -> ConfigError:
    parts = []
    errors = exc.errors()
    for error in errors[:MAX_LISTED_ERRORS]:
        key, message = _describe_error(error)
        text = _join(key, message)
        for path, item in overridden.items():
            if key == path or key.startswith(path + ".") or key.startswith(path + "["):
                text += f" (set by override {_short_text(item)})"
                break
        parts.append(text)
    if len(errors) > MAX_LISTED_ERRORS:
        parts.append(f"and {len(errors) - MAX_LISTED_ERRORS} more problems")
    return ConfigError(f"{'; '.join(parts)} ({label})")


# --- overrides ---------------------------------------------------------------------------------


def _override_items(overrides: Mapping[str, Any] | Sequence[str]) -> list[tuple[str, Any, str]]:
    """(dotted path, parsed value, original text) of each override."""
    if isinstance(overrides, str):
        overrides = [overrides]
    if isinstance(overrides, Mapping):
        pairs = [(str(k), v) for k, v in overrides.items()]
    else:
        pairs = []
        for item in overrides:
            key, sep, text = str(item).partition("=")
            if not sep:
                raise ConfigError(f"override {item!r} must look like key=value, e.g. mass=1450kg")
            pairs.append((key, text))
    if len(pairs) > MAX_OVERRIDES:
        raise ConfigError(f"{len(pairs)} overrides, more than the {MAX_OVERRIDES} allowed")
    items = []
    for key, raw in pairs:
        key = key.strip()
        if len(key) > MAX_OVERRIDE_KEY:
            raise ConfigError(
                f"override key {_short_text(key)!r} is {len(key)} characters long; "
                "keys are dotted paths such as engine.rev_limit"
            )
        if not key or any(not p for p in key.split(".")) or not _KEY.fullmatch(key):
            raise ConfigError(
                f"override key {_short_text(key)!r} must be a dotted path such as engine.rev_limit"
            )
        item = f"{key}={_short_text(raw) if isinstance(raw, str) else repr(raw)}"
        value = _override_value(raw, key) if isinstance(raw, str) else raw
        items.append((key, value, item))
    return items


#: Most overrides at once, longest key and longest value text. [-]
MAX_OVERRIDES = 100
MAX_OVERRIDE_KEY = 200
MAX_OVERRIDE_VALUE = 20_000
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_DIGIT_SEPARATOR = re.compile(r"\d_\d")


def _override_value(text: str, key: str = "") -> Any:
    """A TOML value if the text is one (``1450``, ``[3.5, 2.4]``, ``true``), else the text.

    An empty value, a value longer than MAX_OVERRIDE_VALUE and numbers with ``_`` digit
    separators (``1_000``: TOML reads it, but in ``--set`` it is more likely a typo) are
    refused.
    """
    shown = f"{key}={_short_text(text)}"
    if not text.strip():
        raise ConfigError(f"override {shown!r} has no value; write key=value, e.g. mass=1450kg")
    if len(text) > MAX_OVERRIDE_VALUE:
        raise ConfigError(
            f"override {key} has a value of {len(text)} characters, more than the "
            f"{MAX_OVERRIDE_VALUE} allowed"
        )
    stripped = text.strip()
    if _DIGIT_SEPARATOR.search(stripped) and not stripped.startswith(("'", '"')):
        raise ConfigError(
            f"override {shown!r}: write numbers without '_' digit separators "
            f"(e.g. {stripped.replace('_', '')})"
        )
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except RecursionError:
        raise ConfigError(f"override {key}: the value is nested too deeply") from None
    except tomllib.TOMLDecodeError:
        if "\n" in text or "\r" in text:
            raise ConfigError(f"override {key}: the value must be on one line") from None
        return stripped


def _apply_override(raw: dict[str, Any], path: str, value: Any) -> None:
    from lapsim.vehicle.config import Vehicle

    parts = path.split(".")
    models: list[type[BaseModel]] = [Vehicle]
    node = raw
    for depth, part in enumerate(parts):
        prefix = ".".join(parts[:depth])
        candidates = _pick(models, node.get("kind"))
        if part not in _valid_keys(candidates):
            where = f"[{prefix}]" if prefix else "the top level"
            raise ConfigError(
                f"unknown override key '{path}': {where} has no key '{part}'; valid keys: "
                f"{', '.join(_valid_keys(candidates))}"
            )
        if depth == len(parts) - 1:
            node[part] = value
            return
        field = next((_fields(m)[part] for m in candidates if part in _fields(m)), None)
        sub = _models_in(field[1].annotation) if field else []
        if not sub:
            raise ConfigError(
                f"override key '{path}': '{prefix + '.' if prefix else ''}{part}' "
                "is a value, not a table"
            )
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"override key '{path}': '{part}' in the file is not a table")
        node, models = child, sub


# --- public API ---------------------------------------------------------------------------------


def load_vehicle(
    name_or_path: str | Path, overrides: Mapping[str, Any] | Sequence[str] = ()
) -> Vehicle:
    """Load a bundled preset or a vehicle TOML file, with optional overrides.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A preset name such as ``"subaru-wrx-sti-2010"``, ``"fsae"`` or ``"formula"``
        (case-insensitive), or the path of a ``.toml`` file.
    overrides : mapping or sequence of str, optional
        Dotted keys set on the raw file before validation, so units and checks apply:
        ``["engine.rev_limit=7100rpm", "mass=1450kg", "transmission.gear_ratios=[3.5,2.4]"]``
        or ``{"tire.pressure": "30 psi"}``. Values are read as TOML values when they are
        (numbers, lists, booleans, quoted strings), otherwise as strings.

    Returns
    -------
    Vehicle

    Raises
    ------
    ConfigError
        Unknown preset or missing file, invalid TOML (with line and column), an unknown key
        (listing the valid keys), an unknown override key, or any invalid value (naming the
        file, the dotted key, the value and what was expected; several joined with "; ").
    """
    from pydantic import ValidationError

    from lapsim.vehicle.config import Vehicle

    text, label = _read_source(name_or_path)
    raw = _parse_toml(text, label)
    overridden: dict[str, str] = {}
    for path, value, item in _override_items(overrides):
        _apply_override(raw, path, value)
        overridden[path] = item
    try:
        return Vehicle.model_validate(raw)
    except ValidationError as exc:
        raise _config_error(exc, label, overridden) from None


def check_vehicle(name_or_path: str | Path) -> None:
    """Raise the :class:`ConfigError` of :func:`load_vehicle` for an unknown preset, a missing
    file or one that cannot be read as text, without validating it: a command checks its
    ``--car`` before any work."""
    _read_source(name_or_path)


def list_vehicles() -> list[VehicleInfo]:
    """Summaries of the bundled presets, sorted by name.

    Returns
    -------
    list of VehicleInfo
    """
    infos = []
    for name in preset_names():
        car = load_vehicle(name)
        infos.append(
            VehicleInfo(
                name=name,
                title=car.name,
                description=car.description,
                mass=car.mass,
                power_peak=car.engine.power_peak,
                power_peak_speed=car.engine.power_peak_speed,
            )
        )
    return infos
