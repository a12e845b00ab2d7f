"""Every bundled track with every bundled car: runs, respects the bound, plausible figures.

Slow (about a minute): run with ``make test-slow``.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track, track_names
from lapsim.io.vehicle_files import load_vehicle, preset_names
from lapsim.simulate.lap import simulate_lap

pytestmark = pytest.mark.slow


@functools.cache
def _car(name):
    return load_vehicle(name)


@pytest.mark.parametrize("track", track_names())
@pytest.mark.parametrize("car", preset_names())
def test_every_track_with_every_car(track, car):
    trk = load_track(track)
    vehicle = _car(car)
    lap = simulate_lap(trk, vehicle)
    assert np.isfinite(lap.lap_time) and lap.lap_time > 0
    assert np.all(lap.speed <= lap.speed_bound * (1 + 1e-12))
    assert np.all(np.isfinite(lap.speed)) and np.all(lap.speed >= 0)
    assert np.all(lap.rpm <= vehicle.engine.rev_limit * 60 / (2 * np.pi) * (1 + 1e-9))
    assert np.all((lap.throttle >= 0) & (lap.throttle <= 1) & (lap.brake >= 0) & (lap.brake <= 1))
    mean_speed = lap.length / lap.lap_time
    assert 5.0 < mean_speed < 110.0  # the formula car averages 93 m/s at Indianapolis
    assert np.abs(lap.accel_lat).max() < 6.5 * 9.81
    assert lap.sector_times == pytest.approx(np.full(3, lap.lap_time / 3), rel=0.9)
    assert sum(lap.sector_times) == pytest.approx(lap.lap_time)


@pytest.mark.parametrize("step", [0.5, 1.0, 2.0, 5.0])
def test_lap_time_converges_with_the_step(step):
    trk = load_track("Spielberg", step=step)
    fine = simulate_lap(load_track("Spielberg", step=0.25), _car("formula")).lap_time
    assert simulate_lap(trk, _car("formula")).lap_time == pytest.approx(fine, rel=0.01 * step)
