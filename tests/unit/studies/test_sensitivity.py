"""Lap-time sensitivities (lapsim.studies): hand-computed answers on a ring, steps and
parameters as written on the command line, errors that name what is wrong, and the smoothness
flag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lapsim.errors import ConfigError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies import sensitivity as sens
from lapsim.studies.parameters import parameter, with_value
from tests.conftest import GRAVITY, circle_path, point_mass_car
from tests.unit.studies.conftest import mincurv_line

RADIUS = 50.0  # [m]


def ring_lap_time(mu: float) -> float:
    """A circle driven at the grip limit: v = sqrt(mu g R), T = 2 pi R / v."""
    return 2.0 * math.pi * RADIUS / math.sqrt(mu * GRAVITY * RADIUS)


def test_friction_on_a_ring_is_the_hand_computed_central_difference():
    car = point_mass_car()
    mu = car.tire.mu_lat
    steps = sens.parse_steps(["tire.friction=+2%", "mass=+10kg"])
    result = sens.sensitivity(circle_path(RADIUS), car, steps)
    friction, mass = result.rows
    expected = 0.5 * (ring_lap_time(1.02 * mu) - ring_lap_time(0.98 * mu))
    assert friction.sensitivity == pytest.approx(expected, rel=2e-3)
    assert friction.lap_time_plus < result.lap_time < friction.lap_time_minus
    assert mass.sensitivity == pytest.approx(0.0, abs=1e-6)  # the grip limit has no mass in it
    assert friction.smooth and mass.smooth
    assert len(result.evaluations) == 1 + 2 * 2


def test_a_step_is_absolute_with_units_or_relative():
    rev = parameter("engine.rev_limit")
    step = rev.parse_step("+100rpm")
    assert not step.relative and step.amount == pytest.approx(100 * math.pi / 30)
    assert step.new_value(700.0, -1.0) == pytest.approx(700.0 - 100 * math.pi / 30)
    rel = parameter("mass").parse_step("-1%")
    assert rel.relative and rel.new_value(1000.0) == pytest.approx(990.0)
    assert parameter("chassis.cg_height").parse_step("-1cm").amount == pytest.approx(-0.01)
    assert parameter("aero.drag_area").parse_step("+0.02").amount == pytest.approx(0.02)  # SI


@pytest.mark.parametrize(
    ("path", "step", "words"),
    [
        ("engine.rev_limt", "+1", ["engine.rev_limt", "no field 'rev_limt'", "rev_limit"]),
        ("engine", "+1", ["engine", "not a numeric field"]),
        ("transmission.gear_ratios", "+1%", ["gear_ratios", "not a numeric field"]),
        ("mass", "5kg", ["mass='5kg'", "signed step"]),
        ("mass", "+0kg", ["mass='+0kg'", "not zero"]),
        ("engine.rev_limit", "+100kg", ["engine.rev_limit", "speed of rotation", "100.0 kg"]),
        ("engine.power", "+5", ["engine.power", "in %"]),
    ],
)
def test_bad_parameters_and_steps_are_errors_that_name_them(path, step, words):
    with pytest.raises(ConfigError) as info:
        parameter(path).parse_step(step)
    for word in words:
        assert word in str(info.value)


def test_a_step_that_makes_an_invalid_car_names_the_field_and_the_value():
    fsae = load_vehicle("fsae")
    with pytest.raises(ConfigError, match=r"engine.rev_limit = 13000 rpm makes an invalid car"):
        with_value(fsae, parameter("engine.rev_limit"), fsae.engine.rev_limit + 100 * math.pi / 30)


def test_a_parameter_given_twice_or_without_a_step_is_an_error():
    with pytest.raises(ConfigError, match="given twice"):
        sens.parse_steps(["mass=+1kg", "mass=-1kg"])
    with pytest.raises(ConfigError, match="PATH=STEP"):
        sens.parse_steps(["mass"])


def test_changed_values_follow_through_like_a_loaded_car():
    """A value set by :func:`with_value` is the car loaded with that value: the rev limit of a
    synthesized torque curve re-synthesizes the curve to it, the power scale scales the
    curve's peaks."""
    sti = load_vehicle("subaru-wrx-sti-2010")
    rev = 7100 * math.pi / 30
    mine = with_value(sti, parameter("engine.rev_limit"), rev)
    loaded = load_vehicle("subaru-wrx-sti-2010", overrides=["engine.rev_limit=7100rpm"])
    assert mine == loaded
    stronger = with_value(sti, parameter("engine.power"), 1.01)
    np.testing.assert_allclose(
        max(stronger.engine.torque_curve.torque), 1.01 * max(sti.engine.torque_curve.torque)
    )
    assert with_value(sti, parameter("mass"), sti.mass) == sti


def test_default_set_on_a_car_whose_table_ends_at_its_rev_limit_says_why_it_skips_it():
    track, car = load_track("small_track"), load_vehicle("fsae")
    result = sens.sensitivity(track, car)
    assert [r.param for r in result.rows] == [p for p, _ in sens.DEFAULT_STEPS]
    rev = result.rows[0]
    assert math.isnan(rev.sensitivity) and rev.note.startswith("not evaluated: ")
    assert "extend the table" in rev.note
    others = result.rows[1:]
    assert all(math.isfinite(r.sensitivity) for r in others)
    # on the mincurv line of the car as it is, the fastest over the schedules shared
    line = mincurv_line("small_track", "fsae")
    assert result.line == "mincurv" and result.line_headline == "on the mincurv line"
    assert result.own_schedule_lap_time == simulate_lap(line.path, car).lap_time
    assert result.lap_time <= result.own_schedule_lap_time < simulate_lap(track, car).lap_time


def test_a_parameter_asked_for_by_name_that_makes_an_invalid_car_is_an_error():
    track, car = load_track("small_track"), load_vehicle("fsae")
    with pytest.raises(ConfigError, match="rev_limit"):
        sens.sensitivity(track, car, sens.parse_steps(["engine.rev_limit=+100rpm"]))


def test_a_relative_step_of_a_zero_value_is_an_error():
    track, car = load_track("small_track"), load_vehicle("subaru-wrx-sti-2010")
    assert car.aero.lift_area == 0.0
    with pytest.raises(ConfigError, match="relative step changes nothing"):
        sens.sensitivity(track, car, sens.parse_steps(["aero.lift_area=+1%"]))


@pytest.mark.parametrize(
    ("times", "shifts", "smooth", "word"),
    [
        ((10.2, 10.0, 9.8), (5, 5, 5), True, ""),
        ((10.2, 10.0, 9.9), (5, 5, 5), True, ""),  # a curve, not a jump: 0.2 and 0.1
        ((10.2, 10.0, 10.0), (5, 5, 5), False, "disagree"),  # flat on one side: a kink
        ((10.2, 10.0, 9.8), (5, 5, 6), True, ""),  # another schedule, on the same slope
        ((10.2, 10.0, 10.0), (5, 5, 6), False, "kink, not a slope); gear changes per lap 5/5/6"),
        ((10.0, 10.0, 10.0), (5, 5, 5), True, ""),  # no effect at all
    ],
)
def test_smoothness_flags_kinks_and_names_a_change_of_gear_changes(times, shifts, smooth, word):
    ok, note = sens._smoothness(*times, shifts)
    assert ok is smooth
    assert word in note


def test_a_line_optimized_for_each_car_is_named_and_shared_with_its_schedule():
    track, car = load_track("fsg"), load_vehicle("fsae")
    result = sens.sensitivity(track, car, sens.parse_steps(["mass=-5kg"]), reoptimize="mincurv")
    assert result.line == "re-optimized by mincurv" and result.study_line is None
    (row,) = result.rows
    assert row.lap_time_plus <= result.lap_time <= row.lap_time_minus  # lighter is faster
    assert result.evaluations[0]["schedule"] in ("own", "mass 275 kg")
