"""Every racing-line method on real circuits: the order of the lap times, the lines inside the
track, and golden lap times with explicit tolerances.

The issue's acceptance test: with the same car, ``mincurv``, ``gates`` and ``mintime`` beat the
``centerline`` and ``mintime`` is the fastest of all. Slow (about 90 s on 2 cores, ``gates`` on Monza
half of it): run with ``make test-slow``. The golden times were measured with this code; a
change beyond the tolerance is a change of the physics or of an optimizer, to be explained.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line
from lapsim.optimize.common import lambda_limits
from lapsim.track.catalog import load_track

pytestmark = pytest.mark.slow

METHODS = ("centerline", "shortest", "mincurv", "gates", "mintime")

#: (track, car): golden lap time per method [s], from the lap simulation on the line.
GOLDEN = {
    ("fsg", "fsae"): {"centerline": 23.542, "shortest": 23.449, "mincurv": 18.657,
                      "gates": 18.601, "mintime": 18.572},
    ("berlin_2018", "tum-research-car"): {"centerline": 93.085, "shortest": 95.219,
                                          "mincurv": 84.903, "gates": 83.676, "mintime": 82.523},
    ("modena_2019", "tum-research-car"): {"centerline": 85.480, "shortest": 91.622,
                                          "mincurv": 84.292, "gates": 83.674, "mintime": 82.573},
    ("Monza", "formula"): {"centerline": 93.116, "shortest": 105.971, "mincurv": 84.003,
                           "gates": 83.428, "mintime": 82.007},
}
#: Tolerance of the golden times: the simulation's own steps are exact to 1e-9, the
#: optimizers stop at their tolerances, and gates stops where a gear change blocks the next
#: step, which moves with the last digits of the line. [s]
TOLERANCE = {"centerline": 0.01, "shortest": 0.05, "mincurv": 0.05, "gates": 0.3, "mintime": 0.1}


@functools.cache
def _solved(track_name: str, car_name: str) -> dict:
    track, car = load_track(track_name), load_vehicle(car_name)
    return {"track": track, "car": car,
            **{method: optimize_line(track, car, method) for method in METHODS}}


@pytest.fixture(scope="module", params=list(GOLDEN), ids=lambda key: f"{key[0]}-{key[1]}")
def circuit(request):
    return request.param, _solved(*request.param)


def test_optimized_lines_beat_the_centerline_and_mintime_is_fastest(circuit):
    _, res = circuit
    base = res["centerline"].lap_time
    for method in ("mincurv", "gates", "mintime"):
        assert res[method].success, f"{method}: {res[method].message}"
        assert res[method].lap_time < base, method
    fastest = min(METHODS, key=lambda method: res[method].lap_time)
    assert fastest == "mintime", {method: res[method].lap_time for method in METHODS}


def test_every_line_keeps_the_car_inside_the_track(circuit):
    _, res = circuit
    lo, hi = lambda_limits(res["track"], res["car"])
    for method in METHODS[1:]:
        lam = res[method].lam
        assert np.all(lam >= lo - 1e-9) and np.all(lam <= hi + 1e-9), method


def test_golden_lap_times(circuit):
    key, res = circuit
    for method, golden in GOLDEN[key].items():
        if golden is not None:
            assert res[method].lap_time == pytest.approx(golden, abs=TOLERANCE[method]), method
