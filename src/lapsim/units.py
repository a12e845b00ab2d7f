"""Units at the edges: the only module of lapsim that knows non-SI units.

Inside the core every quantity is SI (kg, m, s, N, Pa, W, rad/s, N m). Users may write other
units at the edges (TOML files, command-line overrides) as strings such as ``"305 hp"``,
``"290 lb-ft"``, ``"20.7 psi"`` or ``"7000 rpm"``; :func:`to_si` converts them once, at load.
A bare number is taken as already SI.

The common units are converted from a small table of exact factors, so loading a vehicle file
does not pay the cost of importing pint (about 0.7 s). Anything else is handed to one shared,
lazily created `pint <https://pint.readthedocs.io>`_ registry, which also produces the "wrong
dimension" diagnostics. The fast table is checked against pint in the tests.

Conventions
-----------
- ``hp`` is the mechanical (imperial) horsepower, 745.7 W; ``PS`` is the metric horsepower,
  735.5 W.
- ``lb-ft``, ``lb ft``, ``ft-lb``, ``lbf*ft`` and ``ft*lbf`` all mean the pound-force foot (a
  torque); ``Nm`` and ``N m`` mean the newton metre (not the nanometre).
- ``g`` is the gram. Accelerations are written in m/s^2, or in standard gravities as ``g0``
  (also ``gee``), e.g. ``"1.5 g0"`` = 14.71 m/s^2.
- ``Hz`` is refused for speeds of rotation (cycles or radians per second?): write ``rpm`` or
  ``rad/s``.

>>> round(to_si("7000 rpm", "rad/s", where="engine.rev_limit"), 2)
733.04
>>> to_si(1450, "kg", where="mass")
1450.0
>>> format_quantity(733.0382858376184, "rpm")
'7000 rpm'
"""

from __future__ import annotations

import math
import re
from decimal import Decimal
from functools import lru_cache
from typing import Any

from lapsim.errors import ConfigError

__all__ = [
    "describe_dimension",
    "exact_number",
    "format_exact",
    "format_quantity",
    "from_si",
    "is_bare_number",
    "to_si",
    "unit_factor",
]

# --- exact factors for the units people actually write -------------------------------------

_LBF = 4.4482216152605  # pound-force [N] (exact by definition)
_INCH = 0.0254  # [m]
_FOOT = 0.3048  # [m]
_G0 = 9.80665  # standard gravity [m s^-2]

# SI target -> {unit as written (normalized) -> factor to the SI target}
_FAST: dict[str, dict[str, float]] = {
    "kg": {"kg": 1.0, "g": 1e-3, "t": 1e3, "lb": 0.45359237, "lbs": 0.45359237},
    "m": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "km": 1e3, "in": _INCH, "ft": _FOOT},
    "m^2": {"m^2": 1.0, "cm^2": 1e-4, "mm^2": 1e-6, "ft^2": _FOOT**2, "in^2": _INCH**2},
    "kg/m^3": {"kg/m^3": 1.0, "g/cm^3": 1e3},
    "N": {"N": 1.0, "kN": 1e3, "lbf": _LBF, "kgf": _G0},
    "Pa": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "mbar": 1e2, "psi": _LBF / _INCH**2},
    "m/s": {"m/s": 1.0, "km/h": 1.0 / 3.6, "kph": 1.0 / 3.6, "mph": 1609.344 / 3600.0},
    "rad/s": {"rad/s": 1.0, "rpm": math.pi / 30.0},
    "N*m": {"N*m": 1.0, "kN*m": 1e3, "lbf*ft": _LBF * _FOOT, "lbf*in": _LBF * _INCH},
    "W": {"W": 1.0, "kW": 1e3, "MW": 1e6, "hp": 550.0 * _FOOT * _LBF, "PS": 75.0 * _G0},
    "s": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
    "m/s^2": {"m/s^2": 1.0, "g0": _G0, "gee": _G0},
    "N/m": {"N/m": 1.0, "N/mm": 1e3, "kN/m": 1e3, "lbf/in": _LBF / _INCH},
    "N*m/rad": {"N*m/rad": 1.0, "N*m/deg": 180.0 / math.pi},
    "1": {"%": 1e-2, "percent": 1e-2},
}

_FAST_INDEX: dict[str, tuple[str, float]] = {
    unit: (target, factor) for target, table in _FAST.items() for unit, factor in table.items()
}

# What each SI target is, with an example, for error messages.
_EXPECT = {
    "kg": "a mass such as '1450 kg' or '3200 lb'",
    "m": "a length such as '2.625 m', '1530 mm' or '103.3 in'",
    "m^2": "an area such as '0.79 m^2'",
    "kg/m^3": "a density such as '1.225 kg/m^3'",
    "N": "a force such as '9000 N' or '2000 lbf'",
    "Pa": "a pressure such as '32 psi', '2.2 bar' or '220 kPa'",
    "m/s": "a speed such as '70 m/s', '250 km/h' or '155 mph'",
    "rad/s": "a speed of rotation such as '7000 rpm'",
    "N*m": "a torque such as '393 N*m' or '290 lbf*ft'",
    "W": "a power such as '227 kW', '305 hp' or '300 PS'",
    "s": "a time such as '0.1 s' or '100 ms'",
    "m/s^2": "an acceleration such as '9.8 m/s^2' or '1.2 g0'",
    "N/m": "a stiffness such as '38500 N/m', '38.5 N/mm' or '220 lbf/in'",
    "N*m/rad": "a roll stiffness such as '440 N*m/deg' or '25000 N*m/rad'",
    "1": "a plain number such as '0.49' or '49 %'",
}

# The way pint spells each SI target.
_PINT_TARGET = {"m^2": "m**2", "kg/m^3": "kg/m**3", "m/s^2": "m/s**2", "1": "dimensionless"}

_TARGET_ALIASES = {
    "": "1",
    "-": "1",
    "N m": "N*m",
    "Nm": "N*m",
    "N.m": "N*m",
    "m**2": "m^2",
    "m/s**2": "m/s^2",
    "kg/m**3": "kg/m^3",
    "dimensionless": "1",
}

#: Longest quantity text read (``"7000 rpm"`` has 8 characters). [-]
MAX_QUANTITY_TEXT = 100

_NUMBER = re.compile(r"^\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$")
_TORQUE_IMPERIAL = {"lbf*ft", "ft*lbf", "lb*ft", "ft*lb", "lbs*ft", "ft*lbs", "lbft", "ftlb"}
_TORQUE_SI = {"N*m", "Nm", "m*N"}


def _normalize_unit(text: str) -> str:
    """Spell a unit the way the fast table (and pint) expects: 'lb-ft' -> 'lbf*ft'."""
    s = text.strip().replace("\u00b7", "*").replace("\u00b2", "^2").replace("\u00b3", "^3")
    s = s.replace("**", "^")
    s = re.sub(r"\s*([*/^])\s*", r"\1", s)
    s = re.sub(r"\s+", "*", s)
    # "lb-ft", "lbf.ft", "ft-lbs": a dash or dot between two torque factors means a product
    s = re.sub(r"(?<=[A-Za-z])[-.](?=[A-Za-z])", "*", s)
    if s in _TORQUE_IMPERIAL:
        return "lbf*ft"
    if s in _TORQUE_SI:
        return "N*m"
    if s in ("lbf*in", "in*lbf", "lb*in", "in*lb"):
        return "lbf*in"
    if s in ("m2", "sq*m", "sqm"):
        return "m^2"
    if s == "rev/min" or s == "r/min" or s == "RPM":
        return "rpm"
    if s == "gee":
        return "gee"
    return s


def _canonical_target(unit: str) -> str:
    unit = unit.strip()
    unit = _TARGET_ALIASES.get(unit, unit)
    return unit


def describe_dimension(unit: str) -> str:
    """Describe what a quantity in this SI unit is, with an example, for messages.

    Parameters
    ----------
    unit : str
        An SI unit as used by lapsim, e.g. ``"rad/s"``.

    Returns
    -------
    str
        For example ``"a speed of rotation such as '7000 rpm'"``.

    >>> describe_dimension("Pa")
    "a pressure such as '32 psi', '2.2 bar' or '220 kPa'"
    """
    target = _canonical_target(unit)
    return _EXPECT.get(target, f"a quantity convertible to {target}")


# --- pint, created on first need ------------------------------------------------------------


@lru_cache(maxsize=1)
def _registry() -> Any:
    import pint

    reg: pint.UnitRegistry = pint.UnitRegistry()
    reg.define("PS = 75 * kilogram_force * meter / second")
    reg.define("gee = 9.80665 * meter / second ** 2")
    return reg


@lru_cache(maxsize=512)
def _pint_factor(unit: str, target: str) -> float:
    """Factor from ``unit`` to ``target`` through pint; raise ValueError with the reason."""
    reg = _registry()
    try:
        source = reg.parse_units(unit)
    except Exception:  # pint raises several unrelated types on a bad string
        raise ValueError(f"unknown unit {unit!r}") from None
    quantity = reg.Quantity(1.0, source)
    pint_target = _PINT_TARGET.get(target, target)
    try:
        factor = float(quantity.to(pint_target).magnitude)
    except Exception:
        raise ValueError("wrong dimension") from None
    if target == "rad/s" and "radian" not in str(quantity.to_base_units().units):
        raise ValueError(
            f"{unit!r} is ambiguous for a speed of rotation (cycles or radians per second?); "
            "write 'rpm' or 'rad/s'"
        )
    return factor


def unit_factor(unit: str, target: str) -> float:
    """Multiplicative factor that converts a value in ``unit`` to the SI unit ``target``.

    Parameters
    ----------
    unit : str
        The unit as a user would write it, e.g. ``"lb-ft"``.
    target : str
        The SI unit lapsim uses, e.g. ``"N*m"``.

    Returns
    -------
    float
        ``value_si = value * factor``. [target / unit]

    Raises
    ------
    ValueError
        If the unit is unknown or of another dimension.

    >>> round(unit_factor("lb-ft", "N*m"), 6)
    1.355818
    """
    target = _canonical_target(target)
    normalized = _normalize_unit(unit)
    if target == "m/s^2" and normalized == "g":
        raise ValueError(
            "'g' is read as the gram; write accelerations in m/s^2, or in standard "
            "gravities as '1.5 g0'"
        )
    known = _FAST_INDEX.get(normalized)
    if known is not None and target in _FAST:
        if known[0] != target:
            raise ValueError("wrong dimension")
        return known[1]
    return _pint_factor(normalized, target)


def is_bare_number(value: object) -> bool:
    """True for a number, or a string that is only a number: such values are taken as SI.

    >>> is_bare_number(7100), is_bare_number(" 7100 "), is_bare_number("7100 rpm")
    (True, True, False)
    """
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    if isinstance(value, str):
        match = _NUMBER.match(value)
        return match is not None and match.group(2) == ""
    return False


def _show(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, int) and abs(value) > 10**15:
        return f"an integer of {len(str(abs(value)))} digits"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def to_si(value: object, unit: str, *, where: str, bare_unit: str | None = None) -> float:
    """Convert a user-written quantity to the SI unit ``unit``.

    Parameters
    ----------
    value : float, int or str
        A number (taken as already SI, or in ``bare_unit`` if given) or a string with a unit
        such as ``"305 hp"``, ``"290 lb-ft"``, ``"20.7 psi"``, ``"7000 rpm"`` or ``"1450kg"``.
    unit : str
        The SI unit wanted: ``"kg"``, ``"m"``, ``"m^2"``, ``"kg/m^3"``, ``"N"``, ``"Pa"``,
        ``"m/s"``, ``"rad/s"``, ``"N*m"``, ``"W"``, ``"s"``, ``"m/s^2"``, ``"N/m"`` or ``"1"``
        (dimensionless); other pint-readable units also work.
    where : str
        Where the value came from, for the error message, e.g. ``"car.toml: engine.rev_limit"``;
        may be empty.
    bare_unit : str, optional
        Unit of bare numbers instead of SI (e.g. ``"rpm"`` for a table with
        ``speed_unit = "rpm"``).

    Returns
    -------
    float
        The value in ``unit``. [unit]

    Raises
    ------
    ConfigError
        On an unparsable string, an unknown unit, a wrong dimension or a non-finite number; the
        message names ``where``, the value and the expected kind of quantity.

    Examples
    --------
    >>> round(to_si("305 hp", "W", where="engine"), 1)
    227438.5
    >>> round(to_si("290 lb-ft", "N*m", where="engine"), 2)
    393.19
    >>> to_si("7000 kg", "rad/s", where="car.toml: engine.rev_limit")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    lapsim.errors.ConfigError: car.toml: engine.rev_limit: expected a speed ... '7000 kg'
    """
    target = _canonical_target(unit)
    prefix = f"{where}: " if where else ""
    expected = describe_dimension(target)

    def fail(reason: str = "") -> ConfigError:
        tail = f" ({reason})" if reason and reason != "wrong dimension" else ""
        return ConfigError(f"{prefix}expected {expected}, got {_show(value)}{tail}")

    if isinstance(value, bool) or value is None:
        raise fail()
    if isinstance(value, str) and len(value) > MAX_QUANTITY_TEXT:
        raise ConfigError(f"{prefix}expected {expected}, got a text of {len(value)} characters")
    try:
        if isinstance(value, (int, float)):
            magnitude, unit_text = float(value), ""
        elif isinstance(value, str):
            match = _NUMBER.match(value)
            if match is None:
                raise fail("no number in front of the unit")
            magnitude, unit_text = float(match.group(1)), match.group(2)
        else:
            raise fail()
    except OverflowError:
        raise fail("not a finite number") from None
    if not math.isfinite(magnitude):
        raise fail("not a finite number")
    if unit_text == "":
        if bare_unit is None:
            return magnitude
        unit_text = bare_unit
    try:
        factor = unit_factor(unit_text, target)
    except ValueError as exc:
        raise fail(str(exc)) from None
    return magnitude * factor


def from_si(value_si: float, unit: str) -> float:
    """Express an SI value in another unit of the same dimension (for display).

    Parameters
    ----------
    value_si : float
        The value in SI. [SI]
    unit : str
        Display unit, e.g. ``"rpm"``, ``"psi"``, ``"kW"``.

    Returns
    -------
    float
        The value in ``unit``. [unit]

    >>> round(from_si(733.0382858376184, "rpm"), 6)
    7000.0
    """
    return value_si / _display_factor(unit)


@lru_cache(maxsize=256)
def _display_factor(unit: str) -> float:
    normalized = _normalize_unit(unit)
    if normalized in ("", "1", "-"):
        return 1.0
    known = _FAST_INDEX.get(normalized)
    if known is not None:
        return known[1]
    reg = _registry()
    return float(reg.Quantity(1.0, reg.parse_units(normalized)).to_base_units().magnitude)


def _plain(number: float, digits: int) -> str:
    text = f"{number:.{digits}g}"
    if "e" in text and 1e-7 <= abs(number) < 1e16:
        text = format(Decimal(text), "f")
    return text


def format_quantity(value_si: float, unit: str, *, digits: int = 6) -> str:
    """Format an SI value in a display unit, e.g. ``"7000 rpm"``.

    Parameters
    ----------
    value_si : float
        The value in SI. [SI]
    unit : str
        Display unit; ``"1"`` or ``""`` for a plain number.
    digits : int, default 6
        Significant digits.

    Returns
    -------
    str

    >>> format_quantity(227438.4608, "kW", digits=4)
    '227.4 kW'
    """
    text = _plain(from_si(value_si, unit), digits)
    if _normalize_unit(unit) in ("", "1", "-"):
        return text
    return f"{text} {unit}"


def format_exact(value_si: float, unit: str, *, si_unit: str) -> str:
    """Format an SI value in a display unit so that :func:`to_si` gives it back exactly.

    The shortest decimal that converts back bit-for-bit is chosen, so ``733.0382858376184``
    rad/s is written ``"7000 rpm"``. If no decimal in ``unit`` converts back exactly, the SI
    value is written in ``si_unit`` instead.

    Parameters
    ----------
    value_si : float
        The value in SI. [si_unit]
    unit : str
        Display unit, e.g. ``"rpm"``; ``"1"`` for a plain number.
    si_unit : str
        The SI unit of ``value_si``, e.g. ``"rad/s"``.

    Returns
    -------
    str
        For example ``"7000 rpm"``, or only the number when ``unit`` is ``"1"``.

    >>> format_exact(to_si("20.7 psi", "Pa", where=""), "psi", si_unit="Pa")
    '20.7 psi'
    """
    plain = _normalize_unit(unit) in ("", "1", "-")
    number = exact_number(value_si, unit, si_unit=si_unit)
    if number is None:
        number, unit = repr(float(value_si)), si_unit
        plain = _canonical_target(si_unit) == "1"
    return number if plain else f"{number} {unit}"


def exact_number(value_si: float, unit: str, *, si_unit: str) -> str | None:
    """The shortest decimal d with ``to_si(d, si_unit, bare_unit=unit) == value_si``, or None.

    Parameters
    ----------
    value_si : float
        The value in SI. [si_unit]
    unit : str
        Display unit of the decimal.
    si_unit : str
        The SI unit of ``value_si``.

    Returns
    -------
    str or None
        The decimal as text, or None when no decimal in ``unit`` converts back exactly.
    """
    value_si = float(value_si)
    if _normalize_unit(unit) in ("", "1", "-"):
        factor = 1.0
    else:
        factor = unit_factor(unit, si_unit)  # the very factor to_si multiplies by
    guess = value_si / factor
    for digits in range(1, 18):
        text = _plain(guess, digits)
        if float(text) * factor == value_si:
            return text
    for start in (guess, value_si / factor):
        probe = start
        for direction in (math.inf, -math.inf):
            probe = start
            for _ in range(4):
                probe = math.nextafter(probe, direction)
                if probe * factor == value_si:
                    return repr(probe)
    return None
