"""Every racing-line method on real circuits: the order of the lap times, the lines inside the
track, and golden lap times with explicit tolerances.

The issue's acceptance test: with the same car, ``mincurv``, ``gates`` and ``mintime`` beat the
``centerline`` and ``mintime`` is the fastest of all (or within 0.1 % of the fastest, see
:data:`MINTIME_SLACK`). Slow (4 m 52 s on 2 cores, ``gates`` on Monza most of it): run with
``make test-slow``. A change beyond the tolerance is a change of the physics or of an optimizer,
to be explained.

How the golden times were made: ``python -m tests.regression.test_racing_lines`` prints them
(every method's lap time and status, simulated on its line). Re-made for the four-wheel lap
simulation of issue 8 at commit a8f6e0c (2026-12-15) on an Intel Xeon (2 cores, KVM), numpy
2.4.6, scipy 1.17.1, numba 0.68.1, with OpenBLAS's default kernel only. On the earlier model
``centerline``, ``shortest``, ``mincurv`` and ``mintime`` gave the same times to 1e-4 s with
every OpenBLAS kernel, numba CPU name and NumPy loop variant tried; ``gates`` did not (it
descends a piecewise-smooth lap time and where it stops moves with the last bits of its
arithmetic; its half-spread was up to 0.17 s on berlin_2018), so its golden is rounded to
0.01 s and its tolerance, 0.5 %, is about 2.5 times that spread. The spread across kernels was
not re-measured on the new model.

Re-made again at commit 2cdc289 (2026-12-15, same machine) for the shift that lasts exactly its
time and the driver model's down-shift rule (issue 9): fsg / fsae and Monza / formula moved
(before: fsg / fsae 24.106, 23.979, 19.475, 19.425, 19.255 s; Monza / formula 95.789, 107.961,
86.497, 86.19, 84.49 s); the TUM research car has one gear and did not move.

Re-made at commit 0cf726c (2026-12-22, the same kind of machine) for issue 18: the driver
model's gear rules (fsg / fsae centerline 23.482 -> 23.494, shortest 23.397 -> 23.409, mincurv
19.136 -> 19.162, gates 19.12 -> 19.15 s; Monza / formula shortest 107.455 -> 107.437, gates
85.77 -> 85.85 s, the rest within 0.01 s) and the optimal control driving the gearbox (mintime:
fsg / fsae 18.925 -> 18.860 s, -0.35 %; Monza / formula 84.23 -> 84.207 s); the TUM research
car (one gear) did not move.

The previous goldens (point-mass lap simulation) for comparison: fsg / fsae 23.542, 23.449,
18.657, 18.601, 18.572 s; berlin_2018 93.085, 95.219, 84.903, 83.85, 82.523 s; modena_2019
85.480, 91.622, 84.292, 83.54, 82.573 s; Monza / formula 93.116, 105.971, 84.003, 83.37,
82.007 s (centerline, shortest, mincurv, gates, mintime).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line
from lapsim.optimize.common import lambda_limits

pytestmark = pytest.mark.slow

METHODS = ("centerline", "shortest", "mincurv", "gates", "mintime")

#: (track, car): golden lap time per method [s], from the lap simulation on the line (see the
#: module docstring for how and where they were measured).
GOLDEN = {
    ("fsg", "fsae"): {
        "centerline": 23.494,
        "shortest": 23.409,
        "mincurv": 19.162,
        "gates": 19.15,
        "mintime": 18.86,
    },
    ("berlin_2018", "tum-research-car"): {
        "centerline": 95.978,
        "shortest": 97.347,
        "mincurv": 87.678,
        "gates": 87.0,
        "mintime": 85.694,
    },
    ("modena_2019", "tum-research-car"): {
        "centerline": 88.408,
        "shortest": 93.799,
        "mincurv": 87.142,
        "gates": 86.63,
        "mintime": 85.636,
    },
    ("Monza", "formula"): {
        "centerline": 95.320,
        "shortest": 107.437,
        "mincurv": 86.155,
        "gates": 85.85,
        "mintime": 84.207,
    },
}
#: Tolerance of the golden times, relative to the lap time. The simulation's own steps are exact
#: to 1e-9 and the QP and NLP solvers stop at their tolerances (the same times to 1e-4 s on every
#: machine variant tried): 0.01 % to 0.1 %. ``gates``: 0.5 % (0.09 s on fsg, 0.42 s on the
#: circuits), about 2.5 times the largest half-spread seen across machines (0.17 s on
#: berlin_2018), and less than half of what a start that stopped at its mincurv start line would
#: be off by (1.05 s on berlin_2018). [-]
TOLERANCE = {"centerline": 1e-4, "shortest": 5e-4, "mincurv": 5e-4, "gates": 5e-3, "mintime": 1e-3}
#: The optimized lines beat the centerline by at least this share of its lap time (measured:
#: 1.4 % for mincurv on modena_2019, the least; 9 % to 20 % elsewhere). [-]
GAIN_OVER_CENTERLINE = 0.01
#: ``mintime`` is the fastest, or within this share of the fastest: ``gates`` minimizes the
#: simulated lap time itself (on fsg it ends 0.17 s behind mintime on the current model, 0.03 s
#: on the earlier one), so a machine on which gates stops a little further on is no failure of
#: either. [-]
MINTIME_SLACK = 1e-3


@functools.cache
def _solved(track_name: str, car_name: str) -> dict:
    track, car = load_track(track_name), load_vehicle(car_name)
    return {
        "track": track,
        "car": car,
        **{method: optimize_line(track, car, method) for method in METHODS},
    }


@pytest.fixture(scope="module", params=list(GOLDEN), ids=lambda key: f"{key[0]}-{key[1]}")
def circuit(request):
    return request.param, _solved(*request.param)


def test_optimized_lines_beat_the_centerline_and_mintime_is_fastest(circuit):
    _, res = circuit
    base = res["centerline"].lap_time
    for method in ("mincurv", "gates", "mintime"):
        assert res[method].success, f"{method}: {res[method].message}"
        assert res[method].lap_time < (1.0 - GAIN_OVER_CENTERLINE) * base, method
    times = {method: res[method].lap_time for method in METHODS}
    assert times["mintime"] <= (1.0 + MINTIME_SLACK) * min(times.values()), times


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
            assert res[method].lap_time == pytest.approx(golden, rel=TOLERANCE[method]), method


def main() -> None:
    """Print every method's lap time and status on the golden circuits (see the docstring)."""
    from tests.regression.provenance import provenance

    print(provenance("python -m tests.regression.test_racing_lines"))
    for key in GOLDEN:
        res = _solved(*key)
        print(
            f"{key[0]} / {key[1]}: "
            + ", ".join(f"{m} {res[m].lap_time:.4f} s ({res[m].status})" for m in METHODS)
        )


if __name__ == "__main__":
    main()
