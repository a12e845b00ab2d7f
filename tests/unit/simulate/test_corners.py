"""The driver's table of corners (lapsim.simulate.corners) on paths whose corners are known:
a stadium (two straights, two half circles), a chicane, a straight."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lapsim.simulate.corners import corner_columns, find_corners
from lapsim.simulate.lap import simulate_lap
from lapsim.track.path import Path
from tests.conftest import GRAVITY, point_mass_car, straight_path

STRAIGHT = 300.0  # [m]
RADIUS = 40.0  # [m]
STEP = 1.0  # [m]


def stadium() -> Path:
    """Counter-clockwise: a straight along +x from the origin, a half circle left, a straight
    back, a half circle left; exact curvature."""
    xs, ys, ks = [], [], []
    n_straight = int(STRAIGHT / STEP)
    n_arc = int(round(math.pi * RADIUS / STEP))
    for i in range(n_straight):
        xs.append(i * STEP), ys.append(0.0), ks.append(0.0)
    for i in range(n_arc):
        a = -math.pi / 2 + math.pi * i / n_arc
        xs.append(STRAIGHT + RADIUS * math.cos(a)), ys.append(RADIUS + RADIUS * math.sin(a))
        ks.append(1.0 / RADIUS)
    for i in range(n_straight):
        xs.append(STRAIGHT - i * STEP), ys.append(2 * RADIUS), ks.append(0.0)
    for i in range(n_arc):
        a = math.pi / 2 + math.pi * i / n_arc
        xs.append(RADIUS * math.cos(a)), ys.append(RADIUS + RADIUS * math.sin(a))
        ks.append(1.0 / RADIUS)
    return Path.from_arrays(np.array(xs), np.array(ys), np.array(ks), closed=True)


@pytest.fixture(scope="module")
def stadium_lap():
    return simulate_lap(stadium(), point_mass_car())


def test_a_stadium_has_two_left_corners_in_driving_order(stadium_lap):
    car = point_mass_car()
    corners = find_corners(stadium_lap)
    assert [c.number for c in corners] == [1, 2]
    assert [c.direction for c in corners] == ["left", "left"]
    arc = math.pi * RADIUS
    length = stadium_lap.length

    def after_turn_in(c, at):  # distance from the corner's turn-in (the second one ends
        return (at - c.turn_in) % length  # across the start line, by the running mean)

    for c, turn_in in zip(corners, (STRAIGHT, 2 * STRAIGHT + arc), strict=True):
        # the running mean over 10 m moves the threshold crossing by at most half of it
        assert c.turn_in == pytest.approx(turn_in, abs=6.0)
        assert after_turn_in(c, c.exit) == pytest.approx(arc, abs=11.0)
        assert 0.0 < after_turn_in(c, c.apex) < after_turn_in(c, c.exit)
        assert c.radius == pytest.approx(RADIUS, rel=1e-6)
        # steady cornering at the grip limit: v = sqrt(mu g R)
        assert c.min_speed == pytest.approx(math.sqrt(car.tire.mu_lat * GRAVITY * RADIUS), rel=0.01)
        assert c.turn_in - 200.0 < c.brake_point < c.brake_release <= c.min_speed_at
        assert after_turn_in(c, c.min_speed_at) <= after_turn_in(c, c.throttle_pickup)
        assert after_turn_in(c, c.throttle_pickup) < after_turn_in(c, c.exit)
        assert c.gear >= 1


def test_the_brake_point_is_where_the_lap_starts_braking(stadium_lap):
    lap = stadium_lap
    first = find_corners(lap)[0]
    i = int(np.searchsorted(lap.distance, first.brake_point))
    assert lap.brake[i] > 0.0 and lap.brake[i - 1] == 0.0
    j = int(np.searchsorted(lap.distance, first.brake_release))
    assert lap.brake[j] > 0.0 and lap.brake[j + 1] == 0.0


def test_a_chicane_is_two_corners_one_each_way():
    n = 400
    s = np.arange(n) * STEP
    kappa = np.where((s > 100) & (s < 140), 1 / 30.0, 0.0) - np.where(
        (s > 145) & (s < 185), 1 / 30.0, 0.0
    )
    heading = np.concatenate([[0.0], np.cumsum(kappa[:-1] * STEP)])
    x = np.concatenate([[0.0], np.cumsum(np.cos(heading[:-1]) * STEP)])
    y = np.concatenate([[0.0], np.cumsum(np.sin(heading[:-1]) * STEP)])
    lap = simulate_lap(Path.from_arrays(x, y, kappa, closed=False), point_mass_car())
    corners = find_corners(lap)
    assert [c.direction for c in corners] == ["left", "right"]
    assert corners[0].exit < corners[1].turn_in


def test_a_straight_has_no_corners_and_an_empty_table():
    lap = simulate_lap(straight_path(300.0), point_mass_car())
    assert find_corners(lap) == []
    columns = corner_columns([])
    assert list(columns)[:3] == ["corner", "direction", "brake_point_m"]
    assert all(v == [] for v in columns.values())


def test_a_radius_limit_below_the_corners_finds_none_and_a_bad_one_is_an_error(stadium_lap):
    assert find_corners(stadium_lap, max_radius=RADIUS * 0.9) == []
    with pytest.raises(ValueError, match="max_radius"):
        find_corners(stadium_lap, max_radius=0.0)
