"""The driver model's gear rules: when a shift may begin, and where the driver shifts up."""

from __future__ import annotations

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.gear_rules import GEAR_HOLD_TIME, SHIFT_GAP, may_shift
from lapsim.simulate.lap import packed, simulate_lap
from lapsim.vehicle.powertrain import gear_force
from lapsim.vehicle.shift_speeds import force_crossings
from tests.conftest import straight_path


def test_a_shift_waits_for_the_gap_and_a_reversal_for_the_hold_time():
    assert may_shift(0, 0.0, 1) and may_shift(0, 0.0, -1)  # no shift yet
    assert not may_shift(-1, SHIFT_GAP * 0.99, -1)  # a second down-shift too soon
    assert may_shift(-1, SHIFT_GAP, -1)
    assert not may_shift(-1, GEAR_HOLD_TIME * 0.99, 1)  # 3-2-3 within the hold time
    assert may_shift(-1, GEAR_HOLD_TIME, 1)


def _shifts(lap):
    """(index, direction) of every gear change of a lap, at the point it begins."""
    at = np.flatnonzero(np.diff(lap.gear) != 0) + 1
    return at, np.sign(lap.gear[at] - lap.gear[at - 1])


@pytest.mark.parametrize("name", ["fsae", "formula", "subaru-wrx-sti-2010"])
def test_on_a_straight_every_up_shift_is_at_the_force_crossover_or_the_limiter(name):
    # from a standing start the driver shifts up where the next gear gives more drive force
    # (the crossover of the two gears' full-load force curves), or at the rev limiter if the
    # gear keeps more force to there: never later because a higher limit allows it
    car = load_vehicle(name, ["transmission.shift_time=0.05s"])
    p, tab = packed(car)
    lap = simulate_lap(straight_path(2000.0, 0.25), car)
    at, direction = _shifts(lap)
    ups = at[direction > 0]
    assert len(ups) >= 3
    crossing, _ = force_crossings(p, tab)
    previous = -np.inf
    for i in ups:
        g = int(lap.gear[i - 1]) - 1  # 0 = first
        v = lap.speed[i]
        at_limit = lap.engine_speed[i - 1] >= p.rev_limit * (1 - 1e-6)
        gains = gear_force(p, tab, v, g + 1) > gear_force(p, tab, v, g)
        assert at_limit or gains, (g, v)
        assert v >= crossing[g] or at_limit  # the force crossings bound the crossover
        # ... and not a point later: a step before, the next gear had no more force yet and
        # the engine was below the limiter, or the last shift had begun within the gap
        v_before = lap.speed[i - 1]
        early = gear_force(p, tab, v_before, g + 1) > gear_force(p, tab, v_before, g)
        limited = lap.engine_speed[i - 2] >= p.rev_limit * (1 - 1e-6)
        assert not (early or limited) or lap.time[i - 1] - previous < SHIFT_GAP, (g, v_before)
        previous = lap.time[i]


@pytest.mark.parametrize(
    ("track", "name"), [("Monza", "formula"), ("Spielberg", "fsae"), ("fsg", "fsae")]
)
def test_no_shift_within_the_gap_and_no_reversal_within_the_hold_time(track, name):
    lap = simulate_lap(load_track(track), load_vehicle(name))
    at, direction = _shifts(lap)
    started = lap.time[at]
    gaps = np.diff(started)
    assert np.all(gaps >= SHIFT_GAP - 1e-9)
    reversal = direction[1:] != direction[:-1]
    assert np.all(gaps[reversal] >= GEAR_HOLD_TIME - 1e-9)
    # so four down-shifts take at least three gaps, never a few metres
    downs = at[direction < 0]
    if len(downs) >= 4:
        assert np.min(lap.time[downs[3:]] - lap.time[downs[:-3]]) >= 3 * SHIFT_GAP - 1e-9
