"""The drivable lap (lapsim.simulate.driver): a human driver's limits, respected."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.drivability import DriverLimits, demands
from lapsim.simulate.driver import steering_cap
from lapsim.simulate.lap import simulate_lap

#: Limits that bind nowhere: rates far above anything a lap asks, no pedal change time.
UNBOUNDED = DriverLimits(
    steering_rate=1e6,
    throttle_apply_rate=1e6,
    throttle_release_rate=1e6,
    brake_apply_rate=1e6,
    brake_release_rate=1e6,
    pedal_change_time=1e-9,
    shift_interval=1e-9,
)

CASES = [("Monza", "subaru-wrx-sti-2010"), ("fsg", "fsae"), ("Spielberg", "formula")]


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[0]}-{c[1]}")
def laps(request):
    track_name, car_name = request.param
    track, car = load_track(track_name), load_vehicle(car_name)
    return simulate_lap(track, car), simulate_lap(track, car, driver=DriverLimits())


@pytest.mark.parametrize(("track_name", "car_name"), CASES)
def test_limits_that_bind_nowhere_give_the_perfect_lap(track_name, car_name):
    track, car = load_track(track_name), load_vehicle(car_name)
    perfect = simulate_lap(track, car)
    human = simulate_lap(track, car, driver=UNBOUNDED)
    assert human.lap_time == pytest.approx(perfect.lap_time, rel=1e-12)
    np.testing.assert_allclose(human.speed, perfect.speed, rtol=1e-12)
    np.testing.assert_array_equal(human.gear, perfect.gear)


def test_the_drivable_lap_asks_nothing_beyond_the_limits(laps):
    perfect, human = laps
    assert demands(perfect), "the perfect driver's lap should ask more than a human can"
    assert demands(human) == []
    # and it costs time, a little
    cost = human.lap_time - perfect.lap_time
    assert 0.0 < cost < 0.02 * perfect.lap_time  # measured: 0.01 % to 1.1 %


def test_pedals_move_at_their_rates(laps):
    _, human = laps
    lim = DriverLimits()
    dt = np.diff(human.time)
    calm = (human.shift[:-1] == 0) & (human.shift[1:] == 0)
    throttle_rate = np.diff(human.throttle) / dt
    brake_rate = np.diff(human.brake) / dt
    tol = 1e-9
    assert np.all(throttle_rate[calm] <= lim.throttle_apply_rate * (1 + tol))
    assert np.all(throttle_rate[calm] >= -lim.throttle_release_rate * (1 + tol))
    assert np.all(brake_rate <= lim.brake_apply_rate * (1 + tol))
    assert np.all(brake_rate >= -lim.brake_release_rate * (1 + tol))
    assert not np.any((human.throttle > 0) & (human.brake > 0))
    # the speed never exceeds the (steering-capped) speed bound
    assert np.all(human.speed <= human.speed_bound * (1 + 1e-12))


def test_the_brake_goes_on_earlier_and_gentler():
    track, car = load_track("Monza"), load_vehicle("subaru-wrx-sti-2010")
    perfect = simulate_lap(track, car)
    human = simulate_lap(track, car, driver=DriverLimits())

    def lift_and_brake(lap):
        k = int(np.flatnonzero(lap.brake > 0)[0])  # the first brake point
        lift = int(np.flatnonzero(lap.throttle[:k] > 0)[-1])  # the last throttle before it
        return lap.time[lift], lap.time[k], lap.brake[k : k + 20]

    # the first chicane: the human lifts earlier, waits the pedal change time, and presses
    # the brake at its rate, where the perfect driver goes from throttle to brake at once
    lift_p, brake_p, _ = lift_and_brake(perfect)
    lift_h, brake_h, pedal_h = lift_and_brake(human)
    assert lift_h < lift_p
    assert brake_h - lift_h >= DriverLimits().pedal_change_time
    assert brake_p - lift_p < DriverLimits().pedal_change_time
    assert pedal_h[0] < 0.5 * pedal_h.max()


def test_steering_cap_by_hand():
    # curvature 0 -> 0.1 1/m over one 1 m segment, wheelbase 2.5 m: the road-wheel angle
    # changes by atan(0.25) rad, so at 1 rad/s the segment takes at least atan(0.25) s
    curvature = np.array([0.0, 0.0, 0.1, 0.1, 0.1])
    seg = np.ones(5)
    cap = steering_cap(curvature, seg, 2.5, 1.0, closed=False)
    limit = 1.0 / math.atan(0.25)
    assert cap[1] == pytest.approx(limit)
    assert cap[2] == pytest.approx(limit)
    assert np.all(np.isinf(cap[[0, 3, 4]]))
    # a closed path also wraps: the jump back to 0 between the last and the first point
    closed = steering_cap(curvature, seg, 2.5, 1.0, closed=True)
    assert closed[4] == pytest.approx(limit) and closed[0] == pytest.approx(limit)


def test_a_slower_driver_is_never_faster():
    track, car = load_track("fsg"), load_vehicle("fsae")
    base = DriverLimits()
    times = [
        simulate_lap(track, car, driver=replace(base, brake_apply_rate=r)).lap_time
        for r in (16.0, 8.0, 4.0, 2.0)
    ]
    assert all(b >= a - 1e-3 for a, b in itertools.pairwise(times))
    assert times[-1] > times[0]


def test_shifts_wait_for_the_interval():
    track, car = load_track("Silverstone"), load_vehicle("formula")
    human = simulate_lap(track, car, driver=DriverLimits(shift_interval=0.6))
    starts = np.flatnonzero(np.diff(human.gear)) + 1
    gaps = np.diff(human.time[starts])
    assert gaps.size > 10
    assert gaps.min() >= 0.6 - 1e-9
