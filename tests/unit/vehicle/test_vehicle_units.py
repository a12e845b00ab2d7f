"""Unit conversion at the edges (lapsim.units)."""

import math
import subprocess
import sys
import textwrap

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lapsim.errors import ConfigError
from lapsim.units import _FAST, format_exact, format_quantity, from_si, to_si


@pytest.mark.parametrize(
    ("text", "unit", "expected", "rel"),
    [
        ("305 hp", "W", 227.4e3, 1e-3),  # mechanical horsepower
        ("290 lbf*ft", "N*m", 393.2, 1e-3),
        ("290 lb-ft", "N*m", 393.2, 1e-3),
        ("290 ft-lbs", "N*m", 393.2, 1e-3),
        ("290 ft*lbf", "N*m", 393.2, 1e-3),
        ("220 lbf/in", "N/m", 38528.0, 1e-4),
        ("20.7 psi", "Pa", 142.7e3, 1e-3),
        ("7000 rpm", "rad/s", 733.04, 1e-5),
        ("1450kg", "kg", 1450.0, 0),
        ("0.35 m^2", "m^2", 0.35, 0),
        ("300 PS", "W", 220.65e3, 1e-4),
        ("227 kW", "W", 227e3, 0),
        ("2.2 bar", "Pa", 220e3, 1e-12),
        ("220 kPa", "Pa", 220e3, 0),
        ("100 km/h", "m/s", 27.7778, 1e-5),
        ("60 mph", "m/s", 26.8224, 1e-12),
        ("38.5 N/mm", "N/m", 38500.0, 1e-12),
        ("1.5 g0", "m/s^2", 14.709975, 1e-12),
        ("2 gee", "m/s^2", 19.6133, 1e-12),
        ("393 Nm", "N*m", 393.0, 0),
        ("393 N m", "N*m", 393.0, 0),
        ("49 %", "1", 0.49, 1e-12),
        ("1530 mm", "m", 1.53, 1e-12),
        ("100 ms", "s", 0.1, 1e-12),
        ("3400 lb", "kg", 1542.21, 1e-5),
    ],
)
def test_to_si_reference_values(text, unit, expected, rel):
    assert to_si(text, unit, where="test") == pytest.approx(expected, rel=rel, abs=0)


def test_bare_numbers_are_si_and_need_no_unit():
    assert to_si(7100, "rad/s", where="x") == 7100.0
    assert to_si("7100", "rad/s", where="x") == 7100.0
    assert to_si(7000, "rad/s", where="x", bare_unit="rpm") == pytest.approx(733.038, rel=1e-6)


def test_hp_is_mechanical_horsepower():
    assert to_si("1 hp", "W", where="x") == pytest.approx(745.69987, rel=1e-8)


def test_fast_table_agrees_with_pint():
    import pint

    reg = pint.UnitRegistry()
    reg.define("PS = 75 * kilogram_force * meter / second")
    reg.define("gee = 9.80665 * meter / second ** 2")
    targets = {"m^2": "m**2", "kg/m^3": "kg/m**3", "m/s^2": "m/s**2", "1": "dimensionless"}
    for target, table in _FAST.items():
        for unit, factor in table.items():
            expected = reg.Quantity(1.0, reg.parse_units(unit)).to(targets.get(target, target))
            assert factor == pytest.approx(expected.magnitude, rel=1e-12), (unit, target)


def test_units_outside_the_fast_table_go_through_pint():
    assert to_si("2 ft*lbf", "N*m", where="x") == pytest.approx(2.7116, rel=1e-4)
    assert to_si("10 knot", "m/s", where="x") == pytest.approx(5.14444, rel=1e-5)
    assert to_si("0.5 turn/s", "rad/s", where="x") == pytest.approx(math.pi, rel=1e-12)


def test_wrong_dimension_names_where_value_and_expectation():
    with pytest.raises(ConfigError) as info:
        to_si("7000 kg", "rad/s", where="car.toml: engine.rev_limit")
    assert str(info.value) == (
        "car.toml: engine.rev_limit: expected a speed of rotation such as '7000 rpm', got '7000 kg'"
    )


@pytest.mark.parametrize(
    ("value", "unit", "fragment"),
    [
        ("7000 rmp", "rad/s", "unknown unit 'rmp'"),
        ("rpm", "rad/s", "no number in front of the unit"),
        ("1e400 m", "m", "not a finite number"),
        ("100 Hz", "rad/s", "ambiguous"),
        ("1.2 g", "m/s^2", "'g' is read as the gram"),
        (True, "m", "got True"),
        (None, "m", "got None"),
        ([1, 2], "m", "got [1, 2]"),
    ],
)
def test_bad_values_raise_config_error(value, unit, fragment):
    with pytest.raises(ConfigError, match=r"^here: expected ") as info:
        to_si(value, unit, where="here")
    assert fragment in str(info.value)


def test_format_quantity_for_display():
    assert format_quantity(733.0382858376184, "rpm") == "7000 rpm"
    assert format_quantity(142721.47596858506, "psi", digits=3) == "20.7 psi"
    assert format_quantity(0.49, "1") == "0.49"
    assert from_si(227438.46, "hp") == pytest.approx(305.0, rel=1e-6)


@settings(max_examples=200, deadline=None)
@given(
    value=st.floats(min_value=1e-6, max_value=1e7, allow_nan=False, allow_infinity=False),
    choice=st.sampled_from(
        [
            ("rpm", "rad/s"),
            ("psi", "Pa"),
            ("kW", "W"),
            ("hp", "W"),
            ("lbf*ft", "N*m"),
            ("km/h", "m/s"),
            ("mm", "m"),
            ("lb", "kg"),
            ("g0", "m/s^2"),
            ("%", "1"),
        ]
    ),
)
def test_format_exact_round_trips_bit_for_bit(value, choice):
    unit, si = choice
    text = format_exact(value, unit, si_unit=si)
    assert to_si(text, si, where="x") == value


def test_loading_a_preset_does_not_import_pint():
    # its CPU time (asserted < 0.2 s here before): benchmarks/bench_inputs.py
    code = textwrap.dedent(
        """
        import sys
        import lapsim.io.vehicle_files as vf
        vf.load_vehicle("fsae")
        print("pint" in sys.modules)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"]
