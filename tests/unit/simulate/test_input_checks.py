"""simulate_lap refuses what it cannot drive: a car too wide, a line off the track, bad sectors."""

from __future__ import annotations

import numpy as np
import pytest

from lapsim.errors import ConfigError, SimulationError, TrackError
from lapsim.optimize.common import lateral_limits
from lapsim.simulate.lap import simulate_lap
from lapsim.track.track import Track
from tests.conftest import point_mass_car


@pytest.fixture(scope="module")
def ring() -> Track:
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    return Track(
        "ring", True, 1.0, 60 * np.cos(t), 60 * np.sin(t), np.full(400, 2.0), np.full(400, 2.0)
    )


@pytest.fixture(scope="module")
def car():
    return point_mass_car()


def test_a_car_wider_than_the_track_is_refused_by_simulate_as_by_optimize(ring):
    wide = point_mass_car(
        "chassis.width=3.4m", "chassis.track_front=1.5m", "chassis.track_rear=1.5m"
    )
    simulate_lap(ring, wide)  # 3.4 m fits in 4 m ...
    with pytest.raises(
        TrackError,
        match=r"ring: the car does not fit: the track is 4.00 m wide "
        r"at s = .* m, narrower than the car \(3.40 m\) plus "
        r"twice the margin \(0.50 m\), 4.40 m",
    ):
        lateral_limits(ring, wide, 0.5)  # ... but not with 0.5 m on each side
    narrow = Track("narrow", True, 1.0, ring.x, ring.y, np.full(400, 1.5), np.full(400, 1.5))
    with pytest.raises(
        TrackError,
        match=r"narrow: the car does not fit: the track is 3.00 m "
        r"wide at s = .* m, narrower than the car \(3.40 m\), "
        r"3.40 m",
    ):
        simulate_lap(narrow, wide)


@pytest.mark.parametrize("margin", [float("nan"), float("inf"), -0.1, "abc"])
def test_the_margin_must_be_finite_and_not_negative(ring, car, margin):
    with pytest.raises(ConfigError, match=r"margin must be a .*number of metres >= 0"):
        lateral_limits(ring, car, margin)


@pytest.mark.parametrize("sectors", [0, -3, 1001, 100000, 2.5, True, "3", None])
def test_sectors_are_a_whole_number_up_to_the_cap(ring, car, sectors):
    with pytest.raises(
        SimulationError,
        match=r"sectors must be a whole number from 1 to 1000, "
        r"got ",
    ):
        simulate_lap(ring, car, sectors=sectors)


def test_no_more_sectors_than_the_line_has_points(ring, car):
    with pytest.raises(
        SimulationError,
        match=r"sectors = 500 is more than the 399 sectors the "
        r"line's 400 points allow",
    ):
        simulate_lap(ring, car, sectors=500)


def test_an_xy_line_off_the_track_names_the_file_and_point(ring, car):
    t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    line = np.column_stack([60 * np.cos(t), 60 * np.sin(t)])
    line[9] *= 63.5 / 60
    with pytest.raises(
        TrackError,
        match=r"my.csv \(on ring\): point 10 at .* is 1.50 m outside "
        r"the track",
    ):
        simulate_lap(ring, car, line=line, line_label="my.csv")


def test_a_line_of_three_points_is_refused(ring, car):
    with pytest.raises(TrackError, match=r"ring: line: need at least 4 points"):
        simulate_lap(ring, car, line=[[60.0, 0.0], [59.9, 1.0], [59.8, 2.0]])


def test_a_line_on_the_track_is_driven(ring, car):
    t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    lap = simulate_lap(ring, car, line=np.column_stack([59 * np.cos(t), 59 * np.sin(t)]))
    assert lap.length == pytest.approx(2 * np.pi * 59, rel=1e-3)
