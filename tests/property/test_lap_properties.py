"""Invariants of the lap simulation on real circuits (hypothesis)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap

TRACKS = ["Monza", "Budapest", "Spielberg", "modena_2019", "fsg"]
CARS = ["subaru-wrx-sti-2010", "fsae", "formula"]
SETTINGS = settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


@functools.cache
def _track(name: str, step: float = 2.0):
    return load_track(name, step=step if name != "fsg" else 0.5)


@functools.cache
def _car(name: str, *overrides: str):
    return load_vehicle(name, overrides=list(overrides))


@SETTINGS
@given(track=st.sampled_from(TRACKS), car=st.sampled_from(CARS), data=st.data())
def test_moving_the_start_keeps_the_flying_lap_time(track, car, data):
    trk = _track(track)
    shift = data.draw(st.floats(0.05, 0.95)) * trk.length
    base = simulate_lap(trk, _car(car)).lap_time
    moved = simulate_lap(trk.shifted_start(shift), _car(car)).lap_time
    # the moved track is resampled at other stations: agree to the discretisation
    assert moved == pytest.approx(base, rel=2e-3)


@SETTINGS
@given(track=st.sampled_from(TRACKS), car=st.sampled_from(CARS))
def test_mirroring_the_track_keeps_the_lap_time(track, car):
    trk = _track(track)
    lap = simulate_lap(trk, _car(car))
    mirror = simulate_lap(trk.mirrored(), _car(car))
    assert mirror.lap_time == pytest.approx(lap.lap_time, rel=1e-9)
    assert mirror.curvature == pytest.approx(-lap.curvature, abs=1e-12)


@SETTINGS
@given(
    track=st.sampled_from(TRACKS),
    car=st.sampled_from(CARS),
    factor=st.floats(1.01, 1.5),
)
def test_less_mass_is_never_slower(track, car, factor):
    base = _car(car)
    heavier = _car(car, f"mass={base.mass * factor}")
    trk = _track(track)
    assert simulate_lap(trk, base).lap_time <= simulate_lap(trk, heavier).lap_time + 1e-9


@SETTINGS
@given(track=st.sampled_from(TRACKS), car=st.sampled_from(CARS), factor=st.floats(1.01, 1.5))
def test_more_power_is_never_slower(track, car, factor):
    base = _car(car)
    torque = [t * factor for t in base.engine.torque_curve.torque]
    stronger = _car(car, f"engine.torque_curve.torque={torque}")
    trk = _track(track)
    assert simulate_lap(trk, stronger).lap_time <= simulate_lap(trk, base).lap_time + 1e-9


@SETTINGS
@given(track=st.sampled_from(TRACKS), car=st.sampled_from(CARS), data=st.data())
def test_speed_never_exceeds_the_bound_on_any_line(track, car, data):
    trk = _track(track)
    n = len(trk.x)
    # a random smooth line across the gates
    k = data.draw(st.integers(1, 6))
    phase = data.draw(st.floats(0, 2 * np.pi))
    amp = data.draw(st.floats(0.0, 0.4))
    lam = 0.5 + amp * np.sin(2 * np.pi * k * np.arange(n) / n + phase)
    lap = simulate_lap(trk, _car(car), line=lam)
    assert np.all(lap.speed <= lap.speed_bound * (1 + 1e-12))
    assert np.all((lap.throttle >= 0) & (lap.throttle <= 1))
    assert np.all((lap.brake >= 0) & (lap.brake <= 1))
    assert np.all(lap.rpm <= _car(car).engine.rev_limit * 60 / (2 * np.pi) * (1 + 1e-9))
    assert np.all(~((lap.throttle > 0) & (lap.brake > 0)))


@settings(max_examples=8, deadline=None, derandomize=True)
@given(track=st.sampled_from(TRACKS), car=st.sampled_from(CARS), seed=st.integers(0, 2**16))
def test_a_tiny_change_of_the_line_changes_the_lap_time_only_a_little(track, car, seed):
    # rounding-level changes must not flip the powertrain logic (optimizers rely on it)
    trk = _track(track)
    lam0 = 0.5 + 0.0 * trk.x
    rng = np.random.default_rng(seed)
    base = simulate_lap(trk, _car(car), line=lam0).lap_time
    nudged = simulate_lap(trk, _car(car), line=lam0 + 1e-9 * rng.standard_normal(len(lam0)))
    assert nudged.lap_time == pytest.approx(base, abs=1e-4)
