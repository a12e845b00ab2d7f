"""Front and rear tyre pressures against a hand-computed optimum."""

from __future__ import annotations

import math

import pytest

from lapsim.errors import ConfigError
from lapsim.studies.axle_pressures import optimize_axle_pressures
from tests.conftest import GRAVITY, circle_path, point_mass_car

# f = 1 + 0.2 x - x^2, x = (p - 200 kPa) / 200 kPa: best at x = 0.1 (220 kPa), f = 1.01
SURFACE = (
    "tire.grip_surface.kind=polynomial",
    "tire.grip_surface.pressure_ref=200kPa",
    "tire.grip_surface.speed_ref=20m/s",
    "tire.grip_surface.coefficients=[[1.0], [0.2], [-1.0]]",
    "tire.grip_surface.pressure_range=['150kPa', '300kPa']",
    "tire.grip_surface.speed_range=['0m/s', '100m/s']",
)


def test_both_axles_end_at_the_surfaces_best_pressure():
    # no load sensitivity: on a circle ay = mu g min(f_front, f_rear), so the least lap time
    # needs both axles at the best pressure: 2 pi R / sqrt(mu g R f*)
    car = point_mass_car(*SURFACE, "tire.pressure=180kPa", "tire.pressure_rear=260kPa")
    radius = 50.0
    result = optimize_axle_pressures(circle_path(radius), car, workers=2)
    assert result.status == "converged", result.message
    assert result.pressures == pytest.approx((220e3, 220e3), abs=300.0)  # 0.04 psi
    expected = 2 * math.pi * radius / math.sqrt(1.2 * GRAVITY * radius * 1.01)
    assert result.lap.lap_time == pytest.approx(expected, rel=1e-6)
    assert result.baseline_pressures == pytest.approx((180e3, 260e3))
    assert result.lap.lap_time < result.baseline.lap_time
    assert len(result.guesses) == 5
    assert len(result.evaluations) == len(
        {(e["pressure_front_kpa"], e["pressure_rear_kpa"]) for e in result.evaluations}
    )
    assert result.vehicle.tire.pressure_rear == pytest.approx(result.pressures[1])


def test_a_flat_lap_claims_no_pair():
    # grip never limits a straight-line run at a constant low speed cap: no pair is better
    from tests.conftest import straight_path

    car = point_mass_car(*SURFACE, "tire.pressure_rear=200kPa", "engine.rev_limit=2000rpm")
    result = optimize_axle_pressures(straight_path(300.0), car, workers=1)
    assert result.status == "flat" and result.pressures is None


def test_bad_guesses_and_bounds_are_named():
    car = point_mass_car(*SURFACE, "tire.pressure_rear=200kPa")
    with pytest.raises(ConfigError, match="starting guess"):
        optimize_axle_pressures(circle_path(50.0), car, guesses=[(100e3, 200e3)])
    with pytest.raises(ConfigError, match="expected a range inside the grip surface's"):
        optimize_axle_pressures(circle_path(50.0), car, bounds=(100e3, 250e3))
    with pytest.raises(ConfigError, match="no grip_surface"):
        optimize_axle_pressures(circle_path(50.0), point_mass_car("tire.pressure_rear=200kPa"))
