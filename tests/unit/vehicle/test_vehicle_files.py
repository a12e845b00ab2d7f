"""Vehicle TOML files: presets, overrides, error messages, dump -> load round trip."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lapsim.errors import ConfigError
from lapsim.io.vehicle_files import (
    dump_vehicle_toml,
    list_vehicles,
    load_vehicle,
    preset_names,
)

RPM = math.pi / 30.0
HP = 745.6998715822702
PSI = 6894.757293168361
PRESETS = ["subaru-wrx-sti-2010", "fsae", "formula", "tum-research-car"]

MINIMAL = """\
name = "test car"
mass = "1450 kg"

[chassis]
wheelbase = "2.6 m"
cg_height = "0.5 m"
weight_dist_front = 0.55
track_front = "1.5 m"
track_rear = "1.5 m"
width = "1.8 m"

[aero]
drag_area = "0.7 m^2"

[tire]
radius = "0.31 m"
mu_long = 1.0
mu_lat = 1.0
load_ref = "3500 N"
pressure = "32 psi"

[engine]
idle_speed = "800 rpm"
rev_limit = "7000 rpm"

[engine.torque_curve]
speed_unit = "rpm"
torque_unit = "lbf*ft"
speed = [800, 4000, 7000]
torque = [150, 290, 230]

[transmission]
gear_ratios = [3.5, 2.4, 1.8, 1.3, 1.0]
final_drive = 3.9
driven_axle = "rear"

[brakes]
max_decel = "1.2 g0"
bias_front = 0.65
"""


def _write(tmp_path, text, name="car.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _error(*args, **kwargs) -> str:
    with pytest.raises(ConfigError) as info:
        load_vehicle(*args, **kwargs)
    return str(info.value)


# --- presets -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_loads(name):
    car = load_vehicle(name)
    assert car.name and car.description
    assert car.engine.torque_curve.speed[-1] >= car.engine.rev_limit


def test_preset_names_are_case_insensitive_and_listed():
    assert sorted(PRESETS) == preset_names()
    assert load_vehicle("FSAE") == load_vehicle("fsae")
    infos = {info.name: info for info in list_vehicles()}
    assert set(infos) == set(PRESETS)
    sti = infos["subaru-wrx-sti-2010"]
    assert sti.power_peak == pytest.approx(305 * HP, rel=0.01)
    assert sti.power_peak_speed == pytest.approx(6000 * RPM, rel=0.01)
    assert sti.mass == 1615.0


def test_sti_preset_uses_the_sourced_figures():
    car = load_vehicle("subaru-wrx-sti-2010")
    assert car.transmission.gear_ratios == (3.636, 2.375, 1.761, 1.346, 0.971, 0.756)
    # overall ratios as computed in SOURCES.md, section 1
    assert car.overall_ratios == pytest.approx(
        [14.180, 9.262, 6.868, 5.249, 3.787, 2.948], abs=6e-4
    )
    assert car.engine.rev_limit == pytest.approx(7000 * RPM)
    assert car.transmission.driven_axle == "all"
    assert car.tire.grip_surface.pressure_range == pytest.approx((17 * PSI, 35 * PSI))
    assert car.tire.grip_factor(20.0) == pytest.approx(1 - 0.64 / 33**2)
    assert car.engine.torque_curve.synthetic


def test_fsae_preset_uses_the_bfr_figures():
    car = load_vehicle("fsae")
    assert car.mass == 335.0  # 267 kg + 68 kg driver
    assert car.transmission.primary_ratio == 2.111 and car.transmission.final_drive == 3.63
    assert car.overall_ratios[3] == pytest.approx(11.065, abs=1e-3)  # 4th, as in SOURCES.md
    assert car.engine.torque(9000 * RPM) == pytest.approx(46.4)
    assert car.engine.power_peak_speed == pytest.approx(10000 * RPM)
    assert car.tire.radius == pytest.approx(0.20701)


# --- errors ------------------------------------------------------------------------------------


def test_unknown_key_names_it_and_lists_the_valid_ones(tmp_path):
    path = _write(tmp_path, MINIMAL.replace('cg_height = "0.5 m"', 'cg_heigth = "0.5 m"'))
    message = _error(path)
    assert (
        "chassis.cg_heigth is not a known key; valid keys in [chassis]: wheelbase, cg_height"
        in message
    )
    assert "chassis.cg_height is missing: expected a length" in message
    assert message.endswith(f"({path})")


def test_wrong_unit_names_key_value_and_dimension(tmp_path):
    path = _write(
        tmp_path, MINIMAL.replace('rev_limit = "7000 rpm"', 'rev_limit = "7000 kg"'), "car.toml"
    )
    assert _error(path) == (
        f"engine.rev_limit: expected a speed of rotation such as '7000 rpm', got '7000 kg' ({path})"
    )


def test_out_of_range_bare_number_suggests_rpm(tmp_path):
    path = _write(tmp_path, MINIMAL.replace('rev_limit = "7000 rpm"', "rev_limit = 7100"))
    assert _error(path) == (
        "engine.rev_limit must be between 100 and 3000 rad/s (about 955 to 28600 rpm), got 7100; "
        f"write '7100 rpm' for rpm ({path})"
    )


def test_negative_drag_area(tmp_path):
    path = _write(tmp_path, MINIMAL.replace('drag_area = "0.7 m^2"', "drag_area = -1.1"))
    assert _error(path) == f"aero.drag_area must be between 0 and 10 m^2, got -1.1 ({path})"


def test_both_brake_limits(tmp_path):
    path = _write(tmp_path, MINIMAL.replace("[brakes]\n", '[brakes]\nmax_force = "9 kN"\n'))
    assert _error(path) == (
        f"brakes needs exactly one of max_force [N] and max_decel [m/s^2], got both ({path})"
    )


def test_pressure_outside_grip_surface_range():
    message = _error("subaru-wrx-sti-2010", ["tire.pressure=40psi"])
    assert message.startswith(
        "tire.pressure = 40 psi (275.8 kPa) is outside the grip surface's valid range 17-35 psi"
    )
    assert message.endswith("(subaru-wrx-sti-2010.toml)")


def test_bad_toml_syntax_names_file_and_line(tmp_path):
    path = _write(tmp_path, 'name = "x"\nmass = 1450\n[chassis\nwheelbase = 2\n')
    message = _error(path)
    assert message.startswith(f"{path}: invalid TOML at line 3, column 9")


def test_several_errors_are_joined(tmp_path):
    text = MINIMAL.replace('driven_axle = "rear"', 'driven_axle = "awd"').replace(
        "weight_dist_front = 0.55", "weight_dist_front = 55"
    )
    message = _error(_write(tmp_path, text))
    assert (
        "chassis.weight_dist_front must be > 0 and < 1, got 55; write '55 %' for percent; "
        in message
    )
    assert "transmission.driven_axle must be 'front', 'rear' or 'all', got 'awd'" in message


def test_unknown_override_key_lists_valid_keys():
    assert _error("fsae", ["engine.rev_limt=7100rpm"]) == (
        "unknown override key 'engine.rev_limt': [engine] has no key 'rev_limt'; valid keys: "
        "torque_curve, idle_speed, rev_limit, throttle_time_constant, turbo"
    )
    assert "the top level has no key 'mas'" in _error("fsae", {"mas": "300 kg"})
    assert "'mass' is a value, not a table" in _error("fsae", ["mass.x=1"])
    assert "must look like key=value" in _error("fsae", ["mass"])


def test_invalid_override_value_is_attributed_to_the_override():
    message = _error("fsae", ["chassis.wheelbase=1580"])
    assert message == (
        "chassis.wheelbase must be between 0.5 and 6 m, got 1580; write '1580 mm' for "
        "millimetres (set by override chassis.wheelbase=1580) (fsae.toml)"
    )


def test_unknown_preset_and_missing_file(tmp_path):
    assert "bundled preset (formula, fsae, subaru-wrx-sti-2010, tum-research-car)" in _error(
        "mazda-mx5"
    )
    assert "vehicle file not found" in _error(tmp_path / "nope.toml")


def test_grip_surface_kind_must_be_known():
    message = _error("subaru-wrx-sti-2010", ['tire.grip_surface.kind="quadratic"'])
    assert message.startswith(
        "tire.grip_surface.kind must be one of 'polynomial', 'table', got 'quadratic'"
    )


# --- overrides ---------------------------------------------------------------------------------


def test_overrides_with_units():
    car = load_vehicle(
        "subaru-wrx-sti-2010",
        [
            "engine.rev_limit=7100rpm",
            "mass=1450kg",
            "tire.pressure=30psi",
            "transmission.gear_ratios=[3.5,2.4,1.8]",
        ],
    )
    assert car.engine.rev_limit == pytest.approx(7100 * RPM)
    assert car.engine.torque_curve.speed[-1] == pytest.approx(7100 * RPM)  # re-synthesized
    assert car.mass == 1450.0
    assert car.tire.pressure == pytest.approx(30 * PSI)
    assert car.transmission.gear_ratios == (3.5, 2.4, 1.8)


def test_torque_override_on_a_synthesized_preset_round_trips(tmp_path):
    base = load_vehicle("subaru-wrx-sti-2010")
    torque = [1.2 * t for t in base.engine.torque_curve.torque]
    car = load_vehicle("subaru-wrx-sti-2010", [f"engine.torque_curve.torque={torque}"])
    assert car.engine.power_peak == pytest.approx(1.2 * base.engine.power_peak)
    assert car.engine.torque_curve.synthesize is None
    assert load_vehicle(_write(tmp_path, dump_vehicle_toml(car))) == car


def test_overrides_as_mapping_and_new_tables():
    car = load_vehicle(
        "fsae",
        {
            "mass": "740 lb",
            "chassis.roll_stiffness_front": "55 %",
            "transmission.shift_time": "80 ms",
        },
    )
    assert car.mass == pytest.approx(335.66, rel=1e-4)
    assert car.chassis.roll_stiffness_front == pytest.approx(0.55)
    assert car.chassis.lateral_transfer_front == pytest.approx(0.55)
    assert car.transmission.shift_time == pytest.approx(0.08)


def test_user_file_with_unit_keys_in_the_torque_table(tmp_path):
    car = load_vehicle(_write(tmp_path, MINIMAL))
    assert car.engine.torque(4000 * RPM) == pytest.approx(290 * 1.3558179483314004)
    assert car.launch_speed == pytest.approx(1200 * RPM)  # default 1.5 * idle
    assert car.brake_decel_max == pytest.approx(1.2 * 9.80665)


# --- dump -> load --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", PRESETS)
def test_dump_then_load_gives_an_equal_vehicle(name, tmp_path):
    car = load_vehicle(name)
    text = dump_vehicle_toml(car)
    again = load_vehicle(_write(tmp_path, text))
    assert again == car
    assert dump_vehicle_toml(again) == text


def test_dump_writes_every_key_with_units():
    text = dump_vehicle_toml(load_vehicle("subaru-wrx-sti-2010"))
    assert 'rev_limit = "7000 rpm"  # = 733.038285837618' in text
    assert 'peak_power = "305 hp"' in text
    assert 'pressure = "32 psi"' in text
    assert "# roll_stiffness_front: not set" in text
    assert "[tire.grip_surface]" in text and 'kind = "polynomial"' in text


_REV_RANGES = {  # valid rev limits (rpm): above launch speed / power peak, within the table
    "subaru-wrx-sti-2010": (6000, 9000),
    "fsae": (8000, 12900),
    "formula": (10000, 15000),
    "tum-research-car": (3200, 6684),  # within the table (up to 700 rad/s = 6684.5 rpm)
}


@settings(max_examples=30, deadline=None)
@given(
    name=st.sampled_from(PRESETS),
    mass=st.floats(min_value=100, max_value=3000, allow_nan=False),
    mass_unit=st.sampled_from(["kg", "lb"]),
    rev_share=st.floats(min_value=0, max_value=1),
)
def test_random_valid_overrides_round_trip(name, mass, mass_unit, rev_share, tmp_path_factory):
    low, high = _REV_RANGES[name]
    rev = low + rev_share * (high - low)
    car = load_vehicle(name, [f"mass={mass!r} {mass_unit}", f"engine.rev_limit={rev!r}rpm"])
    expected_mass = mass * (0.45359237 if mass_unit == "lb" else 1.0)
    assert car.mass == pytest.approx(expected_mass, rel=1e-12)
    assert car.engine.rev_limit == pytest.approx(rev * RPM, rel=1e-12)
    path = tmp_path_factory.mktemp("dump") / "car.toml"
    path.write_text(dump_vehicle_toml(car), encoding="utf-8")
    assert load_vehicle(path) == car
