"""A more capable car is never slower on the same gear schedule (issue 9's property, its half
that holds).

On every bundled track with every bundled car, each of six improvements (rev limit +100 rpm,
power +1 %, mass -1 %, shift time -10 %, friction +1 %, drag area -1 %) drives the base car's
own gear schedule (the driver model's, given back point for point) no slower than the base
car, beyond 1 ms. The lap time on a fixed schedule is then monotone in the car's capability,
so a least-time schedule found exactly would be too; the driver model's gears are a heuristic,
and a more capable car choosing its own can still lap slower (``benchmarks/bench_monotone.py``).
The full set is the slow tier; two tracks run by default.
"""

from __future__ import annotations

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.parameters import IMPROVEMENTS, parameter, with_value
from tests.regression.golden_runs import all_tracks_cases, all_tracks_key

NOISE = 1e-3  # [s]
DEFAULT = {("Monza", "subaru-wrx-sti-2010"), ("fsg", "fsae")}
CASES = [
    pytest.param(*case, marks=() if case in DEFAULT else pytest.mark.slow)
    for case in all_tracks_cases()
]


@pytest.mark.parametrize(("track", "car"), CASES, ids=[all_tracks_key(*c.values) for c in CASES])
def test_a_more_capable_car_is_not_slower_on_the_same_gears(track, car):
    where, vehicle = load_track(track), load_vehicle(car)
    base = simulate_lap(where, vehicle)
    schedule = np.asarray(base.gear)
    checked = 0
    for path, step_text in IMPROVEMENTS:
        p = parameter(path)
        value = p.parse_step(step_text).new_value(p.value(vehicle))
        try:
            better = with_value(vehicle, p, value)
        except ValueError:
            # a rev limit past the end of the torque table is not an improvement one can make
            assert path == "engine.rev_limit"
            continue
        lap = simulate_lap(where, better, gears=schedule)
        assert lap.lap_time <= base.lap_time + NOISE, (path, step_text)
        checked += 1
    assert checked >= len(IMPROVEMENTS) - 1
