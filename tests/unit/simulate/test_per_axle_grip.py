"""Per-axle tyre pressures: each axle's grip factor at its own pressure, against results
computed by hand."""

from __future__ import annotations

import math

import pytest

from lapsim.simulate.lap import packed, simulate_lap
from lapsim.vehicle.table import speed_grip
from tests.conftest import GRAVITY, circle_path, point_mass_car

# a grip surface linear in pressure about 200 kPa: f = 1 + 0.5 (p - 200 kPa) / 200 kPa
SURFACE = (
    "tire.grip_surface.kind=polynomial",
    "tire.grip_surface.pressure_ref=200kPa",
    "tire.grip_surface.speed_ref=20m/s",
    "tire.grip_surface.coefficients=[[1.0], [0.5]]",
    "tire.grip_surface.pressure_range=['100kPa', '300kPa']",
    "tire.grip_surface.speed_range=['0m/s', '100m/s']",
)


def _factor(pressure_kpa: float) -> float:
    return 1.0 + 0.5 * (pressure_kpa - 200.0) / 200.0


@pytest.mark.parametrize(("front", "rear"), [(240.0, 160.0), (160.0, 240.0), (220.0, 220.0)])
def test_the_axle_with_less_grip_sets_the_cornering_speed(front, rear):
    # no load sensitivity: each axle gives mu f_i of its load, and needs m ay (its share) of
    # the lateral force, so ay = mu g min(f_f, f_r) on a circle: v = sqrt(mu g R min(f_f, f_r))
    car = point_mass_car(*SURFACE, f"tire.pressure={front}kPa", f"tire.pressure_rear={rear}kPa")
    radius = 50.0
    lap = simulate_lap(circle_path(radius), car)
    expected = math.sqrt(1.2 * GRAVITY * radius * min(_factor(front), _factor(rear)))
    assert lap.speed == pytest.approx(expected, rel=1e-7)
    pv = packed(car)
    assert speed_grip(pv.params, pv.table, 20.0) == pytest.approx((_factor(front), _factor(rear)))


def test_one_pressure_for_all_four_is_the_same_as_no_rear_pressure():
    one = point_mass_car(*SURFACE, "tire.pressure=230kPa")
    both = point_mass_car(*SURFACE, "tire.pressure=230kPa", "tire.pressure_rear=230kPa")
    assert not one.tire.per_axle and both.tire.per_axle
    assert (
        simulate_lap(circle_path(50.0), one).lap_time
        == simulate_lap(circle_path(50.0), both).lap_time
    )


def test_a_rear_pressure_outside_the_surface_is_named():
    from lapsim.errors import ConfigError

    with pytest.raises(ConfigError, match=r"tire.pressure_rear = 50.76 psi \(350 kPa\) is outside"):
        point_mass_car(*SURFACE, "tire.pressure_rear=350kPa")
