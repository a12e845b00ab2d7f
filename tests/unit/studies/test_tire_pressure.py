"""Tyre pressure for a track (lapsim.studies.tire_pressure): a known optimum found from every
guess, a flat response said to be flat, the design report's premise, and clear errors."""

from __future__ import annotations

import pytest

from lapsim.errors import ConfigError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.parameters import editable
from lapsim.studies.tire_pressure import PRESSURE_TOLERANCE, optimize_pressure
from lapsim.vehicle.config import Vehicle

PSI = 6894.757293168


def _with_surface(coefficients, **tire):
    data = editable(load_vehicle("subaru-wrx-sti-2010"))
    data["tire"]["grip_surface"]["coefficients"] = coefficients
    data["tire"].update(tire)
    return Vehicle.model_validate(data)


@pytest.fixture(scope="module")
def small():
    return load_track("small_track")


def test_the_best_grip_is_found_from_every_guess(small):
    # f = 1 - c (x - x0)^2, no speed term: the grip is best at x0 at every speed, so on a
    # track where grip limits the car the lap is fastest there: 33 psi (1 - 0.15) = 28.05 psi
    c, x0 = 0.64, -0.15
    car = _with_surface([[1.0 - c * x0 * x0], [2.0 * c * x0], [-c]])
    result = optimize_pressure(small, car)
    assert result.status == "converged"
    assert result.pressure == pytest.approx(33 * PSI * (1 + x0), abs=2 * PRESSURE_TOLERANCE)
    assert [g.guess / PSI for g in result.guesses] == pytest.approx([17, 26, 35])
    for g in result.guesses:
        assert g.pressure == pytest.approx(result.pressure, abs=2 * PRESSURE_TOLERANCE)
    # never worse than the sweep, and the lap is the car's at that pressure
    sweep = [e["lap_time_s"] for e in result.evaluations if e["source"] == "sweep"]
    assert len(sweep) == 19 and result.lap.lap_time <= min(sweep)
    assert result.vehicle.tire.pressure == result.pressure
    # on the mincurv line of the car as it is, on the schedule the lap shows
    path = result.line.path
    assert result.lap.lap_time == simulate_lap(path, result.vehicle, gears=result.lap.gear).lap_time
    assert result.lap.lap_time <= simulate_lap(path, result.vehicle).lap_time
    assert result.time_gained > 0.0


def test_a_surface_without_pressure_is_flat_and_claims_no_optimum(small):
    car = _with_surface([[1.0, -0.02]])
    result = optimize_pressure(small, car)
    assert result.status == "flat" and result.pressure is None
    assert "flat" in result.message
    assert result.lap.lap_time == result.baseline.lap_time
    assert result.vehicle.tire.pressure == car.tire.pressure


def test_the_best_pressure_falls_with_the_track_speed():
    # the design report's premise, in the STI's illustrative surface: more grip at low speed
    # with a higher pressure, at high speed with a lower one
    car = load_vehicle("subaru-wrx-sti-2010")
    slow = optimize_pressure(load_track("small_track"), car)
    fast = optimize_pressure(load_track("Norisring"), car)
    assert slow.status == fast.status == "converged"
    assert fast.pressure < slow.pressure - 1.0 * PSI


def test_a_stopped_search_keeps_the_best_lap_so_far(small):
    asked = []

    def stop():
        asked.append(1)
        return len(asked) > 5

    result = optimize_pressure(small, load_vehicle("subaru-wrx-sti-2010"), stop=stop, workers=1)
    assert result.status == "interrupted"
    # the laps running when the stop came end (a few: the engine queues two per thread)
    assert 0 < len(result.evaluations) < 19
    best = min(e["lap_time_s"] for e in result.evaluations)
    assert result.lap.lap_time == best and "interrupted" in result.message


def test_bad_settings_are_errors_that_say_what_was_expected(small):
    car = load_vehicle("subaru-wrx-sti-2010")
    with pytest.raises(ConfigError, match=r"starting guess 40 psi: expected a pressure from 17"):
        optimize_pressure(small, car, guesses=[40 * PSI])
    with pytest.raises(ConfigError, match="inside the grip surface's valid range 17 psi"):
        optimize_pressure(small, car, bounds=(10 * PSI, 30 * PSI))
    with pytest.raises(ConfigError, match="has no grip_surface"):
        optimize_pressure(small, load_vehicle("fsae"))
