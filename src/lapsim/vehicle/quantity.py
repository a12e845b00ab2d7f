"""Shared pydantic plumbing of the vehicle models: physical fields with units and ranges.

:func:`QuantityField`, :func:`QuantityListField` and :func:`QuantityPairField` declare a field
in its SI unit with a plausible range, as the metadata of its annotation
(``mass: Annotated[float, QuantityField("kg", ge=30)]``, a float to type checkers); a bare
number is taken as SI, a string may carry a unit (``"7000 rpm"``). :func:`TextField` does the
same for names and notes. :class:`_Model` is the frozen, strict base of every vehicle model. Used by
:mod:`lapsim.vehicle.config`, :mod:`lapsim.vehicle.grip_surface` and
:mod:`lapsim.vehicle.engine_curve`; the public names are re-exported by
:mod:`lapsim.vehicle.config`.
"""

import itertools
import math
import unicodedata
from collections.abc import Sequence
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
)
from pydantic.fields import FieldInfo
from pydantic_core import CoreSchema, PydanticCustomError

from lapsim.errors import ConfigError
from lapsim.units import is_bare_number, to_si, unit_factor

__all__ = [
    "MAX_LIST_ITEMS",
    "QuantityField",
    "QuantityListField",
    "QuantityPairField",
    "TextField",
]

#: Most items in a list of values (a torque table, a grip-surface axis) unless a field says. [-]
MAX_LIST_ITEMS = 1000
#: Most rows, and values per row, of a matrix (grip-surface coefficients and factors). [-]
MAX_MATRIX_SIDE = 64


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
        below = self.low is not None and (x <= self.low if self.low_open else x < self.low)
        above = self.high is not None and (x >= self.high if self.high_open else x > self.high)
        return not (below or above)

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


def _field(spec: _QuantitySpec, shape: str, description: str | None, *metadata: Any) -> FieldInfo:
    """``Field()`` with the unit keys that also carries ``metadata`` (the validators), so that
    one object in ``Annotated[...]`` declares the whole field."""
    info: FieldInfo = _extra(spec, shape, description)
    info.metadata = [*metadata, *info.metadata]
    return info


class _Checked:
    """Annotation metadata: every float of the field's value is read by ``spec``.

    The annotation says what the value is, as one of the forms of ``shape``: ``float`` or
    ``float | None`` (a scalar), ``tuple[float, ...]`` or ``tuple[float, ...] | None`` (a list),
    ``tuple[float, float]`` (a pair). The schema is that of the same type with each float
    validated by ``spec``; None is let through only where the annotation allows it. Any other
    annotation is a mistake in the model and raises TypeError when its validator is built (on
    the model's first validation).
    """

    def __init__(self, spec: _QuantitySpec, shape: str) -> None:
        self.spec = spec
        self.shape = shape

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        spec = self.spec
        item = Annotated[float, BeforeValidator(spec)]
        if self.shape == "scalar" and source is float:
            return handler(item)
        if self.shape == "scalar" and source == float | None:
            return handler(Annotated[float | None, BeforeValidator(lambda v: spec(v, True))])
        if self.shape == "list" and source == tuple[float, ...]:
            return handler(tuple[item, ...])
        if self.shape == "list" and source == tuple[float, ...] | None:
            return handler(tuple[item, ...] | None)
        if self.shape == "pair" and source == tuple[float, float]:
            return handler(tuple[item, item])
        raise TypeError(f"a {self.shape} quantity field cannot be annotated {source!r}")


def QuantityField(
    unit: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    display: str | None = None,
    hints: Sequence[str] = (),
    description: str | None = None,
) -> FieldInfo:
    """Field of a physical quantity stored in the SI unit ``unit``, for ``Annotated``.

    ``wheelbase: Annotated[float, QuantityField("m", ge=0.5, le=6.0)]``; annotate
    ``float | None`` for a field that accepts None ("not set").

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
    description : str, optional
        Field description for the JSON schema.

    Returns
    -------
    pydantic.fields.FieldInfo
        ``Field(json_schema_extra={"unit": unit, ...})`` carrying the validator of the value.
    """
    spec = _QuantitySpec(unit, gt, ge, lt, le, display, hints)
    return _field(spec, "scalar", description, _Checked(spec, "scalar"))


def _spec(unit: str, gt=None, ge=None, lt=None, le=None, display=None, hints=()) -> _QuantitySpec:
    return _QuantitySpec(unit, gt, ge, lt, le, display, hints)


def _at_most(max_items: int, what: str = "items") -> BeforeValidator:
    """Refuse a list longer than ``max_items`` before its items are validated one by one."""

    def check(value: Any) -> Any:
        if isinstance(value, (list, tuple)) and len(value) > max_items:
            raise _fail(f"has {len(value)} {what}, more than the {max_items} allowed")
        return value

    return BeforeValidator(check)


def QuantityListField(
    unit: str, *, description: str | None = None, max_items: int = MAX_LIST_ITEMS, **bounds: Any
) -> FieldInfo:
    """Field of a list of values in ``unit``, for ``Annotated[tuple[float, ...], ...]``.

    Annotate ``tuple[float, ...] | None`` for a field that accepts None. ``bounds`` are the
    keywords of :func:`QuantityField` (``gt``, ``ge``, ``lt``, ``le``, ``display``, ``hints``)
    and apply to every item; a list longer than ``max_items`` is refused before its items are
    read.
    """
    spec = _spec(unit, **bounds)
    return _field(spec, "list", description, _Checked(spec, "list"), _at_most(max_items))


_CONTROL_NAMES = {
    "\x1b": "ESC",
    "\n": "a newline",
    "\r": "a carriage return",
    "\t": "a tab",
    "\x00": "NUL",
    "\x7f": "DEL",
}


def _unsafe(c: str) -> bool:
    category = unicodedata.category(c)
    return category in ("Cc", "Zl", "Zp") or (
        category == "Cf" and ("\u202a" <= c <= "\u202e" or "\u2066" <= c <= "\u2069")
    )


def TextField(max_length: int, *, description: str | None = None) -> FieldInfo:
    """Field of a name or note, for ``Annotated[str, TextField(...)]``: one line of printable
    text, at most ``max_length`` characters. Control characters (ESC, newlines, tabs,
    bidirectional overrides) are refused, so that nothing read from a file can steer a
    terminal."""

    def check(value: Any) -> Any:
        if not isinstance(value, str):
            return value  # pydantic's own "must be a string" follows
        if len(value) > max_length:
            raise _fail(f"is {len(value)} characters long, more than the {max_length} allowed")
        bad = next((i for i, c in enumerate(value) if _unsafe(c)), None)
        if bad is not None:
            c = value[bad]
            what = _CONTROL_NAMES.get(c, f"U+{ord(c):04X}")
            raise _fail(
                f"contains a control character ({what}) at position {bad + 1}; write "
                "plain text on one line"
            )
        return value

    info: FieldInfo = Field(description=description)
    info.metadata = [BeforeValidator(check), *info.metadata]
    return info


def _ordered_pair(pair: tuple[float, float]) -> tuple[float, float]:
    if not pair[0] < pair[1]:
        raise _fail(f"must be [low, high] with low < high, got [{_num(pair[0])}, {_num(pair[1])}]")
    return pair


def QuantityPairField(unit: str, *, description: str | None = None, **bounds: Any) -> FieldInfo:
    """Field of a ``(low, high)`` pair in ``unit`` with low < high, for
    ``Annotated[tuple[float, float], ...]``; ``bounds`` as in :func:`QuantityField`."""
    spec = _spec(unit, **bounds)
    return _field(spec, "pair", description, _Checked(spec, "pair"), AfterValidator(_ordered_pair))


_Fraction = _QuantitySpec("1", None, None, None, None, None, ())
_Matrix = Annotated[
    tuple[
        Annotated[
            tuple[Annotated[float, BeforeValidator(_Fraction)], ...],
            _at_most(MAX_MATRIX_SIDE, "values"),
        ],
        ...,
    ],
    _at_most(MAX_MATRIX_SIDE, "rows"),
    Field(json_schema_extra={"unit": "1", "display_unit": "1", "shape": "matrix"}),
]
_Ratio = Annotated[float, QuantityField("1", gt=0, le=50)]

# Common ranges: speeds of rotation in rpm for people, pressures in psi.
_ROTATION = {"display": "rpm", "hints": ("rpm",)}
_PRESSURE = {"display": "psi", "hints": ("psi", "bar", "kPa")}
_LENGTH_HINTS = {"hints": ("mm", "in")}


def _strictly_increasing(values: Sequence[float]) -> bool:
    return all(b > a for a, b in itertools.pairwise(values))


class _Model(BaseModel):
    """The base of every vehicle model: frozen, every key known. Its validator is built when
    a model is first validated, not when it is defined (``defer_build``): a car read back from
    :mod:`lapsim.io.input_cache` is never validated again, so a lap command builds none."""

    model_config = ConfigDict(frozen=True, extra="forbid", defer_build=True)
