"""Shift points (lapsim.studies.shifts, lapsim.simulate.gears): a lap driven on a gear
schedule, the report's local search and the dynamic programme's schedule it refines."""

from __future__ import annotations

import numpy as np
import pytest

from lapsim.errors import SimulationError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies import shifts as study
from tests.unit.studies.conftest import mincurv_line


@pytest.fixture(scope="module")
def fsg():
    return load_track("fsg"), load_vehicle("fsae")


@pytest.fixture(scope="module")
def fsg_result(fsg):
    return study.optimize_shifts(*fsg, line="centerline")


@pytest.mark.parametrize(
    ("track", "car"),
    [("fsg", "fsae"), ("acceleration", "fsae"), ("Norisring", "subaru-wrx-sti-2010")],
)
def test_a_lap_on_its_own_gears_is_the_same_lap(track, car):
    """The driver model's gears given back as a schedule drive the very same lap."""
    trk, vehicle = load_track(track), load_vehicle(car)
    lap = simulate_lap(trk, vehicle)
    again = simulate_lap(trk, vehicle, gears=lap.gear)
    np.testing.assert_array_equal(again.gear, lap.gear)
    np.testing.assert_array_equal(again.speed, lap.speed)
    assert again.lap_time == lap.lap_time


@pytest.mark.parametrize(
    ("gears", "word"),
    [
        (lambda n: np.ones(n - 1, dtype=int), "one value per point"),
        (lambda n: np.zeros(n, dtype=int), "gear 0 at point 0"),
        (lambda n: np.full(n, 9), "gears 1 to 6"),
        (lambda n: np.full(n, 1.5), "whole numbers"),
    ],
)
def test_a_bad_schedule_is_an_error_that_says_what_is_wrong(fsg, gears, word):
    trk, car = fsg
    with pytest.raises(SimulationError, match=word):
        simulate_lap(trk, car, gears=gears(len(trk.x)))


def test_the_search_is_never_slower_and_its_lap_is_the_schedule_driven(fsg, fsg_result):
    trk, car = fsg
    r = fsg_result
    assert r.lap.lap_time <= r.baseline.lap_time
    assert r.lap.lap_time == min(r.candidates.values())
    assert set(r.candidates) == {"local", "global"}
    again = simulate_lap(trk, car, gears=r.gears)
    assert again.lap_time == r.lap.lap_time
    assert r.status == "converged"
    # the per-shift gains add up to what the moves gained over the schedule searched from
    assert sum(s.time_gained for s in r.shifts) == pytest.approx(
        r.seed_lap_time - r.lap.lap_time, abs=1e-9
    )
    assert r.time_gained == pytest.approx(r.baseline.lap_time - r.lap.lap_time)


def test_the_local_search_ends_where_no_single_move_pays(fsg):
    """The report's search: from its answer, no shift moved one point either way is faster."""
    trk, car = fsg
    r = study.optimize_shifts(trk, car, method="local", line="centerline")
    assert r.method == "local" and r.lap.lap_time <= r.baseline.lap_time
    current = study.shift_indices(r.gears, True)
    assert len(current) == len(study.shift_indices(r.baseline.gear, True))  # none vanished
    path = trk.centerline
    for k in range(len(current)):
        for by in (-1, 1):
            trial = study._moved(r.gears, current, k, by, True)
            if trial is not None:
                assert study._lap_time(path, car, trial) >= r.lap.lap_time - study.MIN_GAIN


def test_moving_a_shift_keeps_the_order_and_stops_at_its_neighbours():
    gears = np.array([1, 1, 2, 2, 3, 3, 3, 2])
    current = study.shift_indices(gears, closed=False)
    assert current.tolist() == [2, 4, 7]
    earlier = study._moved(gears, current, 1, -1, False)
    assert earlier.tolist() == [1, 1, 2, 3, 3, 3, 3, 2]
    assert study._moved(gears, current, 1, -2, False) is None  # onto the previous shift
    later = study._moved(gears, current, 1, 2, False)
    assert later.tolist() == [1, 1, 2, 2, 2, 2, 3, 2]
    assert study._moved(gears, current, 1, 3, False) is None
    assert study._moved(gears, current, 0, -2, False) is None  # the open course's start
    ring = np.array([2, 1, 1, 1, 2, 2])
    at = study.shift_indices(ring, closed=True)
    assert at.tolist() == [1, 4]
    # later by two: across the start line, to point 0
    assert study._moved(ring, at, 1, 2, True).tolist() == [2, 1, 1, 1, 1, 1]
    assert study._moved(ring, at, 1, 3, True) is None  # onto the shift at point 1


def test_the_least_time_schedule_beats_the_driver_model_on_fsg(fsg):
    """Measured (docs/methods/shift-points.md): 23.494 s with the driver model's gears,
    23.286 s on the least-time schedule."""
    trk, car = fsg
    gears = study.global_schedule(trk, car)
    assert gears.shape == (len(trk.x),) and gears.min() >= 1
    assert simulate_lap(trk, car, gears=gears).lap_time == pytest.approx(23.286, abs=0.002)
    assert simulate_lap(trk, car).lap_time == pytest.approx(23.494, abs=0.005)


def test_the_quick_schedule_of_the_gearing_study_is_one_the_lap_drives(fsg):
    trk, car = fsg
    gears = study.heuristic_schedule(trk, car)
    assert gears.shape == (len(trk.x),) and gears.min() >= 1
    assert simulate_lap(trk, car, gears=gears).lap_time < simulate_lap(trk, car).lap_time


def test_bad_search_settings_are_errors(fsg):
    trk, car = fsg
    with pytest.raises(SimulationError, match="method must be one of"):
        study.optimize_shifts(trk, car, method="fastest")
    with pytest.raises(SimulationError, match="step must be"):
        study.optimize_shifts(trk, car, method="local", step=0)


def test_an_interrupted_search_keeps_the_best_schedule_so_far(fsg):
    trk, car = fsg
    asked = []

    def stop():
        asked.append(1)
        return len(asked) > 3

    r = study.optimize_shifts(trk, car, method="local", stop=stop, line="centerline")
    assert r.status == "interrupted"
    assert r.lap.lap_time <= r.baseline.lap_time
    assert simulate_lap(trk, car, gears=r.gears).lap_time == r.lap.lap_time


def test_the_search_drives_the_mincurv_line_of_the_car_by_default(fsg):
    trk, car = fsg
    line = mincurv_line("fsg", "fsae")
    r = study.optimize_shifts(trk, car, method="local", max_sweeps=1)
    assert r.baseline.lap_time == simulate_lap(line.path, car).lap_time
    assert r.lap.lap_time == simulate_lap(line.path, car, gears=r.gears).lap_time
    assert r.lap.lap_time <= r.baseline.lap_time < simulate_lap(trk, car).lap_time
