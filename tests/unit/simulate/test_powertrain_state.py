"""Powertrain state along a lap: gears, shifts, throttle lag, pedals."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.driving import GEAR_HOLD_TIME
from lapsim.simulate.lap import simulate_lap
from lapsim.track.path import Path
from tests.conftest import point_mass_car


def _shift_events(lap):
    starts = np.flatnonzero((lap.shift != 0) & (np.roll(lap.shift, 1) == 0))
    return [(lap.time[i], int(lap.shift[i])) for i in starts]


@pytest.mark.parametrize(
    ("track", "car"),
    [("Monza", "subaru-wrx-sti-2010"), ("Spielberg", "formula"), ("fsg", "fsae"), ("fsi", "fsae")],
)
def test_gears_never_oscillate(track, car):
    lap = simulate_lap(load_track(track), load_vehicle(car))
    events = _shift_events(lap)
    assert events, "a lap without a single gear change"
    for (t0, d0), (t1, d1) in itertools.pairwise(events):
        if d0 != d1:
            assert t1 - t0 >= GEAR_HOLD_TIME - 1e-9, (t0, d0, t1, d1)
    # the gear changes only by one at a time, and only at the start of a shift
    jumps = np.diff(lap.gear)
    assert np.all(np.abs(jumps) <= 1)


def test_the_throttle_lag_slows_the_torque_build_up():
    car_fast = load_vehicle("fsae", overrides=["engine.throttle_time_constant=0s"])
    car_slow = load_vehicle("fsae", overrides=["engine.throttle_time_constant=0.25s"])
    track = load_track("fsg")
    fast, slow = simulate_lap(track, car_fast), simulate_lap(track, car_slow)
    assert slow.lap_time > fast.lap_time
    # the delivered torque follows T' = (T_full - T) / tau: it never rises faster than that
    tau = 0.25
    t, torque = slow.time, slow.engine_torque
    full = np.asarray(car_slow.engine.torque(slow.engine_speed))
    dt_next = np.diff(t)[1:]  # the step that delivers torque[i + 1]
    rise = torque[2:-1] - torque[1:-2]
    allowed = (full[2:-1] - torque[1:-2]) * (1 - np.exp(-1.5 * dt_next[:-1] / tau))
    calm = (slow.shift[1:-2] == 0) & (slow.shift[2:-1] == 0)
    assert np.all(rise[calm] <= np.maximum(allowed[calm], 0) + 1e-9)
    # and the lag is visible: with the pedal floored the torque is below full load for a while
    floored = (np.asarray(slow.limit_names) == "power") & (slow.throttle == 1.0)
    assert np.any(torque[floored] < 0.9 * full[floored])
    assert np.all(
        fast.engine_torque[np.asarray(fast.limit_names) == "power"]
        == pytest.approx(
            np.asarray(car_fast.engine.torque(fast.engine_speed))[
                np.asarray(fast.limit_names) == "power"
            ]
        )
    )


def test_pedals_are_consistent_with_the_acceleration():
    lap = simulate_lap(load_track("Monza"), load_vehicle("subaru-wrx-sti-2010"))
    assert not np.any((lap.throttle > 0) & (lap.brake > 0))
    braking = lap.brake > 0
    assert np.all(lap.accel_long[braking] < 0)
    names = np.asarray(lap.limit_names)
    assert np.all(lap.throttle[names == "power"] == pytest.approx(1.0))
    assert set(names) >= {"cornering", "power", "braking", "shift"}
    assert lap.rpm.max() <= 7000 * (1 + 1e-9)


def test_steering_angle_is_kinematic():
    car = point_mass_car()
    radius = 25.0
    n = 400
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    path = Path.from_arrays(radius * np.cos(th), radius * np.sin(th), np.full(n, 1 / radius), True)
    lap = simulate_lap(path, car)
    assert lap.steering == pytest.approx(math.atan(2.5 / radius))


def test_standing_start_of_an_open_course():
    run = simulate_lap(load_track("acceleration"), load_vehicle("fsae"))
    assert not run.closed
    assert run.speed[0] == 0.0
    assert run.gear[0] == 1
    # a Formula SAE car covers 75 m in roughly 3.5 to 5.5 s
    assert 3.5 < run.lap_time < 5.5
    assert run.time[-1] == pytest.approx(run.lap_time)
