"""Gearing for a track (lapsim.studies.gearing): bounded, ordered, never slower than the car's
own, the top-speed constraint, and errors that say what cannot be met."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lapsim.errors import ConfigError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies import gearing as study


@pytest.fixture(scope="module")
def fsg():
    return load_track("fsg"), load_vehicle("fsae")


@pytest.mark.parametrize("ratios", [False, True])
@pytest.mark.parametrize("schedule", ["driver", "heuristic"])
def test_the_gearing_found_is_bounded_ordered_and_never_slower(fsg, ratios, schedule):
    trk, car = fsg
    r = study.optimize_gearing(
        trk, car, ratios=ratios, gears=schedule, bounds=0.3, line="centerline"
    )
    assert r.status == "converged"
    assert r.lap.lap_time <= r.baseline.lap_time
    fd0 = car.transmission.final_drive
    assert 0.7 * fd0 - 1e-12 <= r.final_drive <= 1.3 * fd0 + 1e-12
    g = np.array(r.gear_ratios)
    g0 = np.array(car.transmission.gear_ratios)
    assert np.all(g <= 1.3 * g0 + 1e-12) and np.all(g >= 0.7 * g0 - 1e-12)
    assert np.all(g[1:] < g[:-1])
    if not ratios:
        assert r.gear_ratios == tuple(car.transmission.gear_ratios)
    # the lap reported is the lap simulation's of the car found, on the schedule it shows
    # (its own, or the car as it is's where that is faster)
    assert r.vehicle.transmission.final_drive == pytest.approx(r.final_drive)
    assert simulate_lap(trk, r.vehicle, gears=r.lap.gear).lap_time == r.lap.lap_time
    if schedule == "driver":
        assert r.lap.lap_time <= simulate_lap(trk, r.vehicle).lap_time
    best = min(e["lap_time_s"] for e in r.evaluations if e["feasible"])
    assert r.lap.lap_time <= best + 1e-9


def test_a_minimum_top_speed_is_met(fsg):
    trk, car = fsg
    wanted = 140 / 3.6
    assert car.top_speed < wanted  # the car's own is too short for it
    r = study.optimize_gearing(trk, car, min_top_speed=wanted, gears="driver")
    assert r.vehicle.top_speed >= wanted
    assert all(e["top_speed_mps"] >= wanted for e in r.evaluations if e["feasible"])


def test_a_top_speed_out_of_reach_is_an_error_that_says_how_far(fsg):
    trk, car = fsg
    with pytest.raises(ConfigError, match=r"at most 155.4 km/h, below the minimum top speed 300"):
        study.optimize_gearing(trk, car, min_top_speed=300 / 3.6)


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"bounds": 0.0}, "bounds"),
        ({"bounds": 0.95}, "bounds"),
        ({"gears": "fast"}, "gears"),
        ({"min_top_speed": -1.0}, "min_top_speed"),
        ({"min_top_speed": math.nan}, "min_top_speed"),
    ],
)
def test_bad_settings_are_errors(fsg, kw, word):
    trk, car = fsg
    with pytest.raises(ConfigError, match=word):
        study.optimize_gearing(trk, car, **kw)


def test_an_interrupted_search_keeps_the_best_so_far(fsg):
    trk, car = fsg
    asked = []

    def stop():
        asked.append(1)
        return len(asked) > 5

    r = study.optimize_gearing(trk, car, gears="driver", stop=stop)
    assert r.status == "interrupted"
    assert r.lap.lap_time <= r.baseline.lap_time
