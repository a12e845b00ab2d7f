"""Vehicle input limits: printable one-line names, list caps, nesting, strict overrides."""

from __future__ import annotations

import pytest

from lapsim.errors import ConfigError
from lapsim.io.vehicle_files import load_vehicle


@pytest.mark.parametrize(
    "value, message",
    [
        ("\x1b[31mred", r"name contains a control character \(ESC\) at position 1"),
        ("two\tcolumns", r"name contains a control character \(a tab\) at position 4"),
        ("abc\u202edcba", r"name contains a control character \(U\+202E\) at position 4"),
        ("n" * 101, r"name is 101 characters long, more than the 100 allowed"),
    ],
)
def test_names_are_one_line_of_printable_text(value, message):
    with pytest.raises(ConfigError, match=message):
        load_vehicle("fsae", {"name": value})


def test_a_newline_in_a_file_name_is_named(tmp_path):
    from tests.robustness.corpus_cars import fsae_text, replace_key

    path = tmp_path / "car.toml"
    path.write_text(replace_key(fsae_text(), "name", '"two\\nlines"'), encoding="utf-8")
    with pytest.raises(
        ConfigError,
        match=r"name contains a control character \(a newline\) "
        r"at position 4; write plain text on one line "
        r"\(.*car.toml\)",
    ):
        load_vehicle(path)


def test_a_unicode_name_is_fine():
    assert load_vehicle("fsae", {"name": "Bólido Fórmula ½ \u2013 速い"}).name.startswith("Bólido")


def test_the_message_never_carries_a_raw_control_character():
    with pytest.raises(ConfigError) as info:
        load_vehicle("fsae", {"name": "\x1b]0;pwned\x07"})
    assert "\x1b" not in str(info.value) and "\x07" not in str(info.value)


def test_at_most_twelve_gears():
    with pytest.raises(
        ConfigError,
        match=r"transmission.gear_ratios has 13 items, more than "
        r"the 12 allowed",
    ):
        load_vehicle("fsae", {"transmission.gear_ratios": [3.0 - 0.1 * i for i in range(13)]})


def test_a_long_list_is_refused_before_its_items_are_read():
    with pytest.raises(ConfigError, match=r"engine.torque_curve.speed has 5000 items"):
        load_vehicle("fsae", {"engine.torque_curve.speed": ["x"] * 5000})


@pytest.mark.parametrize(
    "item, message",
    [
        ("mass=", r"override 'mass=' has no value"),
        (
            "mass=1_000",
            r"override 'mass=1_000': write numbers without '_' digit separators "
            r"\(e.g. 1000\)",
        ),
        ("mass=\n5", r"override mass: the value must be on one line"),
        ("ma ss=5", r"override key 'ma ss' must be a dotted path"),
        ("mass=" + "[" * 3000 + "]" * 3000, r"override mass: the value is nested too deeply"),
        ("mass=" + "1" * 400, r"mass: expected a mass .*, got an integer of 400 digits"),
    ],
)
def test_strict_overrides(item, message):
    with pytest.raises(ConfigError, match=message):
        load_vehicle("fsae", [item])


def test_many_problems_are_counted_not_listed(tmp_path):
    path = tmp_path / "car.toml"
    path.write_text('name = "x"\n', encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    message = str(info.value)
    assert message.count(";") == 5 and "more problems" in message and str(path) in message


@pytest.mark.parametrize(
    "content, message",
    [
        ("x = " + "[" * 3000 + "]" * 3000 + "\n", r"nested too deeply to read"),
        ("[" + ".".join(f"t{i}" for i in range(20)) + "]\n", r"nested more than 8 levels deep"),
    ],
)
def test_deep_nesting_is_refused(tmp_path, content, message):
    path = tmp_path / "car.toml"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"car.toml: .*{message}"):
        load_vehicle(path)


def test_vehicle_files_are_size_limited(tmp_path):
    path = tmp_path / "car.toml"
    with path.open("wb") as fh:
        fh.truncate(300 * 1024)
    with pytest.raises(
        ConfigError,
        match=r"car.toml: the vehicle file is 300 kB, larger than "
        r"the 256 kB lapsim reads",
    ):
        load_vehicle(path)


def test_a_nan_in_a_table_with_a_unit_key_says_finite():
    with pytest.raises(ConfigError, match=r"engine.torque_curve.torque\[1\]: .*not a finite"):
        load_vehicle("fsae", {"engine.torque_curve.torque": [35.0, float("nan")] + [30.0] * 8})
