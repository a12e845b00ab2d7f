"""The drivable lap on every bundled track with every bundled car (slow tier).

The lap a human with the default :class:`~lapsim.simulate.drivability.DriverLimits` can drive
(:mod:`lapsim.simulate.driver`) must not be faster than the perfect driver's (beyond 1 ms: the
driver model's gear choice is a heuristic either way), must ask for nothing the driver model
handles (steering rate, time between shifts, brake release), and may leave only a few stretches
of the kinds it documents as not yet handled: a lift to part throttle at a corner taken without
braking (or a traction limit after a shift), and rare brake points where the look-ahead runs
out a step early.
"""

from __future__ import annotations

import collections

import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.drivability import DriverLimits, demands
from lapsim.simulate.lap import simulate_lap
from tests.regression.golden_runs import all_tracks_cases, all_tracks_key

pytestmark = pytest.mark.slow

CASES = all_tracks_cases()
#: Most stretches a drivable lap may still ask too much, per lap. [-]
MOST_LEFT = 2


@pytest.mark.parametrize(("track", "car"), CASES, ids=[all_tracks_key(*c) for c in CASES])
def test_the_drivable_lap_on_every_track_with_every_car(track, car):
    where, vehicle = load_track(track), load_vehicle(car)
    perfect = simulate_lap(where, vehicle)
    human = simulate_lap(where, vehicle, driver=DriverLimits())
    assert human.lap_time >= perfect.lap_time - 1e-3
    left = demands(human)
    kinds = collections.Counter(d.kind for d in left)
    assert not {"steering", "shift", "brake release", "throttle apply"} & set(kinds), left
    assert len(left) <= MOST_LEFT, left
    # (a throttle release after a shift can be left where the perfect lap had none: the
    # pedal ramped up through the torque's lag meets the traction limit, 10.1 /s against the
    # 10 /s limit on the acceleration courses with the formula car)
    others = [d for d in left if d.kind != "throttle release"]
    assert len(others) <= len(demands(perfect))
