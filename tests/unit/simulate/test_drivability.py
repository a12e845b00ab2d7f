"""Drivability flags (lapsim.simulate.drivability): hand-made laps whose pedal, steering and
gear traces ask a known amount, and the limits' checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lapsim.errors import ConfigError
from lapsim.simulate import drivability as d
from lapsim.simulate.lap import simulate_lap
from tests.conftest import circle_path, point_mass_car


@pytest.fixture(scope="module")
def base_lap():
    return simulate_lap(circle_path(50.0), point_mass_car())


def lap_with(base, **traces):
    """``base`` with its time at 0.1 s per point and the given traces (the rest calm)."""
    n = base.distance.shape[0]
    calm = {
        "time": np.arange(n) * 0.1,
        "throttle": np.full(n, 0.5),
        "brake": np.zeros(n),
        "gear": np.ones(n, dtype=int),
        "curvature": np.zeros(n),
    }
    calm.update(traces)
    return dataclasses.replace(base, **calm)


def test_a_calm_lap_asks_nothing(base_lap):
    assert d.demands(lap_with(base_lap)) == []
    assert set(d.summary([]).values()) == {0}


def test_a_pedal_faster_than_its_rate_is_flagged_with_what_it_asks(base_lap):
    n = base_lap.distance.shape[0]
    throttle = np.full(n, 0.5)
    throttle[10:] = 1.0  # +0.5 in 0.1 s: 5 /s, at the default apply limit (not over it)
    throttle[100:] = 0.0  # -1.0 in 0.1 s: 10 /s, at the release limit
    assert d.demands(lap_with(base_lap, throttle=throttle)) == []
    throttle[200:] = 0.8  # +0.8 in 0.1 s: 8 /s, over 5 /s
    found = d.demands(lap_with(base_lap, throttle=throttle))
    assert [f.kind for f in found] == ["throttle apply"]
    assert found[0].asked == pytest.approx(8.0) and found[0].limit == 5.0
    assert found[0].start == pytest.approx(base_lap.distance[199])
    assert found[0].end == pytest.approx(base_lap.distance[200])


def test_brake_to_throttle_quicker_than_a_driver_moves_a_foot(base_lap):
    n = base_lap.distance.shape[0]
    brake = np.zeros(n)
    brake[50:60] = 0.1
    throttle = np.full(n, 0.0)
    throttle[60:] = 0.1  # next point after the brake: 0.1 s, the default limit (not under)
    assert d.demands(lap_with(base_lap, brake=brake, throttle=throttle)) == []
    limits = d.DriverLimits(pedal_change_time=0.25)
    found = d.demands(lap_with(base_lap, brake=brake, throttle=throttle), limits)
    assert [f.kind for f in found] == ["pedal change"]
    assert found[0].asked == pytest.approx(0.1) and found[0].limit == 0.25


def test_shifts_closer_than_the_driver_can_follow(base_lap):
    n = base_lap.distance.shape[0]
    gear = np.ones(n, dtype=int)
    gear[100:] = 2
    gear[102:] = 3  # 0.2 s after the last one began
    gear[200:] = 4  # 9.8 s later
    found = d.demands(lap_with(base_lap, gear=gear))
    assert [f.kind for f in found] == ["shift"]
    assert found[0].asked == pytest.approx(0.2)


def test_steering_follows_the_curvature(base_lap):
    n = base_lap.distance.shape[0]
    kappa = np.zeros(n)
    kappa[300:] = 0.2  # atan(L * 0.2) in 0.1 s
    lap = lap_with(base_lap, curvature=kappa)
    found = d.demands(lap)
    assert [f.kind for f in found] == ["steering"]
    assert found[0].asked == pytest.approx(np.arctan(lap.wheelbase * 0.2) / 0.1)


def test_limits_are_checked_and_parsed_with_errors_that_name_them():
    with pytest.raises(ValueError, match="steering_rate must be a finite number > 0"):
        d.DriverLimits(steering_rate=0.0)
    limits = d.parse_limits(["steering_rate=0.8", "shift_interval=0.25"])
    assert limits.steering_rate == 0.8 and limits.shift_interval == 0.25
    with pytest.raises(ConfigError, match="KEY one of steering_rate"):
        d.parse_limits(["steer=1"])
    with pytest.raises(ConfigError, match="expected a number"):
        d.parse_limits(["steering_rate=fast"])
    with pytest.raises(ConfigError, match="> 0"):
        d.parse_limits(["pedal_change_time=-1"])
