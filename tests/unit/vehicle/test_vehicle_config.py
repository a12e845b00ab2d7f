"""Vehicle models: validation, helpers, grip surfaces, torque-curve synthesis."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from lapsim.errors import ConfigError
from lapsim.vehicle.config import (
    Brakes,
    Engine,
    PolynomialGripSurface,
    TableGripSurface,
    Tire,
    TorqueSynthesis,
    Transmission,
    synthesize_torque_curve,
)

RPM = math.pi / 30.0
HP = 745.6998715822702
LBF_FT = 1.3558179483314004

STI_PEAKS = {
    "peak_power": "305 hp",
    "peak_power_speed": "6000 rpm",
    "peak_torque": "290 lb-ft",
    "peak_torque_speed": "4000 rpm",
}


def _message(exc: ValidationError) -> str:
    return "; ".join(e["msg"] for e in exc.errors())


def _surface(**changes):
    fields = {
        "pressure_ref": "33 psi",
        "speed_ref": "20 m/s",
        "coefficients": [[1.0, -0.02], [0.0], [-0.64]],
        "pressure_range": ["17 psi", "35 psi"],
        "speed_range": [0, 70],
    }
    return PolynomialGripSurface(**{**fields, **changes})


# --- torque curves -----------------------------------------------------------------------------


def test_synthesized_sti_curve_reproduces_published_peaks():
    engine = Engine(
        torque_curve={"synthesize": STI_PEAKS}, idle_speed="800 rpm", rev_limit="7000 rpm"
    )
    curve = engine.torque_curve
    assert curve.synthetic is True
    assert "not a measurement" in curve.note
    speed, torque = np.asarray(curve.speed), np.asarray(curve.torque)
    assert engine.power_peak == pytest.approx(305 * HP, rel=0.01)
    assert engine.power_peak_speed == pytest.approx(6000 * RPM, rel=0.01)
    assert torque.max() == pytest.approx(290 * LBF_FT, rel=0.01)
    assert speed[np.argmax(torque)] == pytest.approx(4000 * RPM, rel=0.01)
    # power at the table nodes also peaks at 6000 rpm, and the table spans idle to rev limit
    assert speed[np.argmax(speed * torque)] == pytest.approx(6000 * RPM, rel=1e-9)
    assert speed[0] == pytest.approx(800 * RPM) and speed[-1] == pytest.approx(7000 * RPM)
    assert np.all(np.diff(speed) > 0) and np.all(torque > 0)


def test_synthesized_curve_is_smooth_and_monotone_on_each_side_of_the_peaks():
    spec = TorqueSynthesis(**STI_PEAKS)
    speed, torque, _ = synthesize_torque_curve(spec, 800 * RPM, 7000 * RPM)
    power = speed * torque
    i_t, i_p = int(np.argmax(torque)), int(np.argmax(power))
    assert np.all(np.diff(torque[: i_t + 1]) >= 0)
    assert np.all(np.diff(torque[i_t:]) <= 1e-9)
    assert np.all(np.diff(power[: i_p + 1]) >= 0)
    assert np.all(np.diff(power[i_p:]) <= 0)


def test_a_rev_limit_within_rounding_of_the_peak_power_speed_is_that_speed():
    # a rev limit computed or swept to the peak power speed may land an ulp below it
    spec = TorqueSynthesis(**STI_PEAKS)
    w_p = spec.peak_power_speed
    speed, torque, _ = synthesize_torque_curve(spec, 800 * RPM, w_p * (1 - 4e-16))
    assert speed[-1] == pytest.approx(w_p, rel=1e-15)
    assert speed[-1] * torque[-1] == pytest.approx(spec.peak_power, rel=1e-12)
    with pytest.raises(ValueError, match="peak_power_speed <= rev_limit"):
        synthesize_torque_curve(spec, 800 * RPM, w_p - 1 * RPM)


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"peak_power": "700 hp"}, "not less than peak_torque"),
        ({"peak_torque_speed": "6500 rpm"}, "peak_torque_speed < peak_power_speed"),
        ({"peak_power": "150 hp"}, "power at the peak torque"),
    ],
)
def test_inconsistent_peaks_are_rejected(changes, fragment):
    with pytest.raises(ValidationError) as info:
        Engine(
            torque_curve={"synthesize": {**STI_PEAKS, **changes}},
            idle_speed="800 rpm",
            rev_limit="7000 rpm",
        )
    assert fragment in _message(info.value)


def test_table_with_unit_keys_converts_bare_numbers():
    engine = Engine(
        torque_curve={
            "speed_unit": "rpm",
            "torque_unit": "lbf*ft",
            "speed": [1000, 7000],
            "torque": [200, "300 N*m"],
        },
        idle_speed="800 rpm",
        rev_limit="7000 rpm",
    )
    assert engine.torque_curve.speed == pytest.approx((1000 * RPM, 7000 * RPM))
    assert engine.torque_curve.torque == pytest.approx((200 * LBF_FT, 300.0))
    assert engine.torque(4000 * RPM) == pytest.approx(0.5 * (200 * LBF_FT + 300.0))


def test_table_must_reach_the_rev_limit():
    with pytest.raises(ValidationError) as info:
        Engine(
            torque_curve={"speed": [100, 600], "torque": [50, 60]},
            idle_speed=90,
            rev_limit="7000 rpm",
        )
    assert "ends at 5729.6 rpm, below rev_limit 7000 rpm" in _message(info.value)


def test_rev_limit_must_exceed_idle():
    with pytest.raises(ValidationError, match="must be above idle_speed"):
        Engine(
            torque_curve={"speed": [100, 800], "torque": [50, 60]}, idle_speed=600, rev_limit=500
        )


def test_resolved_synthetic_curve_survives_model_dump():
    engine = Engine(
        torque_curve={"synthesize": STI_PEAKS}, idle_speed="800 rpm", rev_limit="7000 rpm"
    )
    again = Engine.model_validate(engine.model_dump())
    assert again == engine
    peaks = again.torque_curve.synthesize
    assert peaks is not None
    assert (peaks.peak_power, peaks.peak_power_speed) == pytest.approx((305 * HP, 6000 * RPM))
    assert (peaks.peak_torque, peaks.peak_torque_speed) == pytest.approx((290 * LBF_FT, 4000 * RPM))
    assert again.torque_curve.torque == engine.torque_curve.torque


def test_explicit_torque_values_win_over_the_synthesis():
    engine = Engine(
        torque_curve={"synthesize": STI_PEAKS}, idle_speed="800 rpm", rev_limit="7000 rpm"
    )
    scaled = [1.1 * t for t in engine.torque_curve.torque]
    for data in (
        {"synthesize": STI_PEAKS, "torque": scaled},
        {**engine.model_dump()["torque_curve"], "torque": scaled},
    ):
        edited = Engine(torque_curve=data, idle_speed="800 rpm", rev_limit="7000 rpm")
        curve = edited.torque_curve
        assert curve.speed == engine.torque_curve.speed
        assert curve.torque == pytest.approx(scaled)
        assert curve.synthesize is None and curve.synthetic
        assert curve.note.endswith("table edited after synthesis")
    with pytest.raises(ValidationError, match="has 2 values, but the synthesized table has"):
        Engine(
            torque_curve={"synthesize": STI_PEAKS, "torque": [1, 2]},
            idle_speed="800 rpm",
            rev_limit="7000 rpm",
        )


def test_out_of_range_bare_speed_suggests_rpm():
    with pytest.raises(ValidationError) as info:
        Engine(torque_curve={"synthesize": STI_PEAKS}, idle_speed="800 rpm", rev_limit=7100)
    assert _message(info.value) == (
        "must be between 100 and 3000 rad/s (about 955 to 28600 rpm), got 7100; "
        "write '7100 rpm' for rpm"
    )


# --- transmission and brakes -------------------------------------------------------------------


def test_overall_ratios_and_decreasing_gears():
    box = Transmission(
        gear_ratios=[2.75, 2.0], primary_ratio=2.111, final_drive=3.63, driven_axle="rear"
    )
    assert box.overall_ratios == pytest.approx([2.75 * 2.111 * 3.63, 2.0 * 2.111 * 3.63])
    with pytest.raises(ValidationError, match="strictly decreasing"):
        Transmission(gear_ratios=[3.5, 2.4, 2.4], final_drive=4, driven_axle="rear")
    with pytest.raises(ValidationError, match="at least one gear"):
        Transmission(gear_ratios=[], final_drive=4, driven_axle="rear")


@pytest.mark.parametrize(
    ("fields", "which"), [({"max_force": 9000, "max_decel": 10}, "both"), ({}, "neither")]
)
def test_brakes_need_exactly_one_limit(fields, which):
    with pytest.raises(ValidationError) as info:
        Brakes(bias_front=0.6, **fields)
    assert _message(info.value) == (
        f"needs exactly one of max_force [N] and max_decel [m/s^2], got {which}"
    )


def test_brake_decel_limit():
    assert Brakes(max_force="9 kN", bias_front=0.6).decel_limit(900.0) == pytest.approx(10.0)
    assert Brakes(max_decel="1.5 g0", bias_front=0.6).decel_limit(900.0) == pytest.approx(
        14.71, rel=1e-3
    )


def test_models_are_frozen_and_forbid_unknown_keys():
    brakes = Brakes(max_decel=10, bias_front=0.6)
    with pytest.raises(ValidationError):
        brakes.bias_front = 0.5
    with pytest.raises(ValidationError, match="Extra inputs"):
        Brakes(max_decel=10, bias_front=0.6, abs=True)


# --- grip surfaces -------------------------------------------------------------------------------


def test_polynomial_surface_is_one_at_reference_and_clamps_speed():
    surface = _surface()
    p_ref = surface.pressure_ref
    assert surface.factor(p_ref, 20.0) == pytest.approx(1.0)
    speeds = np.array([-5.0, 0.0, 20.0, 70.0, 100.0])
    f = surface.factor(p_ref, speeds)
    assert f.shape == speeds.shape
    assert f[0] == f[1] and f[3] == f[4]  # clamped to speed_range
    assert f[1] == pytest.approx(1.02) and f[3] == pytest.approx(0.95)
    low = surface.factor(surface.pressure_range[0], 20.0)
    assert low == pytest.approx(1 - 0.64 * (16 / 33) ** 2)


def test_grip_surface_must_stay_positive_and_is_floored():
    with pytest.raises(ValidationError, match="must stay > 0 over pressure_range"):
        _surface(coefficients=[[1.0], [0.0], [-10.0]])


def test_grip_surface_rejects_pressure_outside_its_range():
    surface = _surface()
    with pytest.raises(ConfigError, match="outside the grip surface's valid range 17-35 psi"):
        surface.factor(300e3, 20.0)


def test_table_surface_interpolates_bilinearly():
    surface = TableGripSurface(
        pressure=["150 kPa", "250 kPa"],
        speed=[0, 40],
        factor=[[0.8, 0.7], [1.0, 0.9]],
        pressure_range=["150 kPa", "250 kPa"],
        speed_range=[0, 40],
    )
    assert surface.factor(200e3, 20.0) == pytest.approx(0.85)
    assert surface.factor(250e3, np.array([0.0, 40.0, 80.0])) == pytest.approx([1.0, 0.9, 0.9])
    with pytest.raises(ValidationError, match="inside the table"):
        TableGripSurface(
            pressure=[150e3, 250e3],
            speed=[0, 40],
            factor=[[1, 1], [1, 1]],
            pressure_range=[100e3, 250e3],
            speed_range=[0, 40],
        )
    with pytest.raises(ValidationError, match="2 rows"):
        TableGripSurface(
            pressure=[150e3, 250e3],
            speed=[0, 40],
            factor=[[1, 1]],
            pressure_range=[150e3, 250e3],
            speed_range=[0, 40],
        )


def test_tire_pressure_outside_grip_range_names_both():
    with pytest.raises(ValidationError) as info:
        Tire(
            radius=0.3,
            mu_long=1.0,
            mu_lat=1.0,
            load_ref=4000,
            pressure="40 psi",
            grip_surface={"kind": "polynomial", **_surface().model_dump()},
        )
    assert _message(info.value) == (
        "= 40 psi (275.8 kPa) is outside the grip surface's valid range 17-35 psi"
    )


def test_tire_grip_factor_defaults_to_one():
    tire = Tire(radius=0.3, mu_long=1.0, mu_lat=1.0, load_ref=4000, pressure="30 psi")
    assert tire.grip_factor(30.0) == 1.0
    assert tire.grip_factor(np.zeros(3)) == pytest.approx([1.0, 1.0, 1.0])
    sensitive = tire.model_copy(update={"load_sensitivity": -0.1})
    assert sensitive.load_factor(8000.0) == pytest.approx(0.9)
