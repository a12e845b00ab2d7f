"""The least-time gear schedule (lapsim.simulate.gears): the programme's time is the minimum
over every schedule a driver may ask for (brute force on short courses), and the lap
simulation on its schedule drives the programme's lap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lapsim.errors import SimulationError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate import gear_rules, gears, kernel
from lapsim.simulate.drivability import DriverLimits
from lapsim.simulate.driving import drive_step, start_state
from lapsim.simulate.gear_rules import GEAR_HOLD_TIME, SHIFT_GAP
from lapsim.simulate.lap import kernel_arrays, packed, simulate_lap
from lapsim.track.path import Path


def _course(curvature, step):
    n = len(curvature)
    x = np.arange(n) * step
    return Path.from_arrays(x, np.zeros(n), np.asarray(curvature, dtype=float), closed=False)


def _car(ratios=(2.75, 2.0, 1.6), *overrides):
    text = ", ".join(str(r) for r in ratios)
    return load_vehicle("fsae", overrides=[f"transmission.gear_ratios=[{text}]", *overrides])


def brute_force(path, vehicle, hold=GEAR_HOLD_TIME, interval=SHIFT_GAP):
    """Every decision sequence a schedule can ask for on an open course (stay, or begin a
    shift up or down one gear, as forward_lap drives it; the driver's rules of the
    programme), walked as a tree. Returns ``(least time, its schedule 1 = first, leaves)``."""
    car = packed(vehicle)
    p, t = car.params, car.table
    curvature, seg = kernel_arrays(path)
    back = kernel.simulate(car, curvature, seg, False, kernel.NO_SCHEDULE).back
    n = curvature.shape[0]
    steps = n - 1
    best = [math.inf, None, 0]
    sched = np.zeros(n, dtype=np.int64)

    def leaf(time):
        best[2] += 1
        if time < best[0]:
            done = sched.copy()
            done[n - 1] = done[n - 2]
            best[0], best[1] = time, done + 1

    def walk(q, v, tq, dtp, time, since, last, g):
        if q == steps:
            leaf(time)
            return
        sched[q] = g
        s = drive_step(p, t, v, tq, dtp, curvature[q], seg[q], back[q + 1], g, 0.0, 1.0, 0.0)
        if v + s.speed > 1e-9:
            walk(q + 1, s.speed, s.torque, s.dt if s.dt > 0 else dtp, time + s.dt,
                 since + s.dt, last, g)  # fmt: skip
        if since < interval:
            return
        for d in (1, -1):
            if last == -d and since < hold:
                continue
            if d > 0 and not gear_rules.can_shift_up(p, t, v, g):
                continue
            if d < 0 and not gear_rules.can_shift_down(p, t, v, g):
                continue
            target, rem, k = g + d, p.shift_time, q
            sv, stq, sdt, stime, ss = v, tq, dtp, time, 0.0
            fresh, moving = True, True
            while k < steps and (fresh or rem > 0.0):
                fresh = False
                sched[k] = target
                s = drive_step(
                    p, t, sv, stq, sdt, curvature[k], seg[k], back[k + 1], target,
                    rem if rem > 0.0 else 0.0, 1.0, 0.0,
                )  # fmt: skip
                if sv + s.speed <= 1e-9:
                    moving = False
                    break
                if rem > 0.0:
                    rem -= s.dt
                sv, stq, stime, ss = s.speed, s.torque, stime + s.dt, ss + s.dt
                sdt = s.dt if s.dt > 0.0 else sdt
                k += 1
            if not moving:
                continue
            if k >= steps:
                leaf(stime)
            else:
                walk(k, sv, stq, sdt, stime, ss, d, target)

    s0 = start_state(p, t, 0.0)
    walk(0, s0.speed, s0.torque, s0.dt_prev, 0.0, s0.since_shift, s0.last_dir, s0.gear)
    return best[0], best[1], best[2]


def test_the_programme_finds_the_least_time_of_every_schedule_on_a_short_course():
    # a standing start, a bend that has to be braked for, and out of it
    curvature = [0.0] * 9 + [0.08] * 3 + [0.0] * 4
    path, car = _course(curvature, 2.5), _car()
    least, schedule, leaves = brute_force(path, car)
    plan = gears.least_time_schedule(path, car, certify=True)
    assert leaves > 50  # the tree has real choices in it
    assert plan.time == pytest.approx(least, rel=0.0, abs=1e-9)
    assert plan.bound == pytest.approx(
        brute_force(path, car, hold=0.0, interval=0.0)[0], rel=0.0, abs=1e-9
    )
    # the schedule drives the programme's lap, and so does the brute force's
    assert simulate_lap(path, car, gears=plan.gears).lap_time == pytest.approx(
        plan.time, rel=0.0, abs=1e-12
    )
    assert simulate_lap(path, car, gears=schedule).lap_time == pytest.approx(
        least, rel=0.0, abs=1e-12
    )


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
@given(
    curvature=st.lists(
        st.sampled_from([0.0, 0.0, 0.02, 0.05, 0.1, -0.06]), min_size=8, max_size=12
    ),
    step=st.floats(1.5, 3.5),
    top=st.floats(1.2, 1.9),
    shift_time=st.floats(0.02, 0.3),
    tau=st.sampled_from([0.0, 0.05, 0.2]),
    interval=st.sampled_from([0.0, 0.0, 0.15]),
)
def test_the_programme_equals_brute_force_on_random_short_courses(
    curvature, step, top, shift_time, tau, interval
):
    path = _course(curvature, step)
    car = _car(
        (2.75, 2.0, top),
        f"transmission.shift_time={shift_time}s",
        f"engine.throttle_time_constant={tau}s",
    )
    least, _, _ = brute_force(path, car, interval=max(SHIFT_GAP, interval))
    driver = None if interval == 0.0 else DriverLimits(shift_interval=interval, steering_rate=1e9)
    plan = gears.least_time_schedule(path, car, driver, certify=True)
    # without the driver's rules the programme is exact; with them, exact where its schedule
    # keeps them anyway (certified), and never below the least time that keeps them
    assert plan.bound == pytest.approx(
        brute_force(path, car, hold=0.0, interval=0.0)[0], rel=0.0, abs=1e-9
    )
    assert plan.time == pytest.approx(least, rel=0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("track", "car", "step"),
    [
        ("small_track", "fsae", 1.0),
        ("acceleration", "fsae", 2.0),
        ("oval", "subaru-wrx-sti-2010", None),
        ("fsg", "fsae", None),
    ],
)
def test_the_lap_on_the_optimal_gears_is_the_programmes_and_no_slower_than_the_drivers(
    track, car, step
):
    trk, vehicle = load_track(track, step=step), load_vehicle(car)
    plan = gears.least_time_schedule(trk.centerline, vehicle)
    lap = simulate_lap(trk, vehicle, gears="optimal")
    assert plan.periodic
    np.testing.assert_array_equal(lap.gear, plan.gears)
    assert lap.lap_time == pytest.approx(plan.time, rel=0.0, abs=1e-9)
    driver_model = simulate_lap(trk, vehicle)
    assert lap.lap_time <= driver_model.lap_time + 1e-9
    assert simulate_lap(trk, vehicle, gears="driver").lap_time == driver_model.lap_time
    # no shift reverses the one before it sooner than the hold time after it began
    starts = np.flatnonzero(np.diff(lap.gear)) + 1
    ups = lap.gear[starts] > lap.gear[starts - 1]
    for k in range(1, starts.shape[0]):
        if ups[k] != ups[k - 1]:
            assert lap.time[starts[k]] - lap.time[starts[k - 1]] >= GEAR_HOLD_TIME - 1e-9


def test_a_driver_shifts_no_sooner_than_their_shift_interval():
    trk, vehicle = load_track("small_track", step=1.0), load_vehicle("fsae")
    limits = DriverLimits(shift_interval=0.6)
    plan = gears.least_time_schedule(trk.centerline, vehicle, limits)
    lap = simulate_lap(trk, vehicle, gears=plan.gears, driver=limits)
    starts = np.flatnonzero(np.diff(plan.gears)) + 1
    assert np.all(np.diff(lap.time[starts]) >= 0.6 - 1e-9)
    assert simulate_lap(trk, vehicle, gears="optimal", driver=limits).lap_time == lap.lap_time


def test_an_unknown_schedule_name_is_an_error_that_lists_the_names():
    trk, vehicle = load_track("small_track"), load_vehicle("fsae")
    with pytest.raises(SimulationError, match="driver, optimal"):
        simulate_lap(trk, vehicle, gears="fastest")


def test_the_command_line_knows_the_same_schedules():
    from lapsim.cli.options import GEAR_SCHEDULES

    assert GEAR_SCHEDULES == gears.SCHEDULES


@pytest.mark.parametrize(("track", "car"), [("fsg", "fsae"), ("oval", "subaru-wrx-sti-2010")])
def test_the_bound_drops_no_state_the_least_time_needs(track, car):
    from lapsim.simulate import gear_bound
    from lapsim.simulate.braking import backward_pass, speed_bound
    from lapsim.simulate.driving import DriveState

    trk, vehicle = load_track(track), load_vehicle(car)
    packed_car = packed(vehicle)
    p, t = packed_car.params, packed_car.table
    curvature, seg = kernel_arrays(trk.centerline)
    back = backward_pass(p, t, curvature, seg, speed_bound(p, t, curvature), True)
    n = curvature.shape[0]
    start = int(np.argmin(back))
    s0 = DriveState(back[start], 0, 0.0, 0.0, 0, 0.0, 1e9, 0, 0.1)
    rules = gears.Rules(GEAR_HOLD_TIME, SHIFT_GAP)
    args = (p, t, curvature, seg, back, True, start, s0, rules, -1, True)
    ceiling = gear_bound.speed_ceiling(p, t, curvature, seg, back, start, s0.speed, n)
    rest = gear_bound.rest_times(seg, start, ceiling, n)
    exact, above = gears._programme(*args, math.inf, 0, ceiling, rest)
    bounded = gears._bounded(*args, ceiling, rest)
    quick, _ = gears._programme(*args, math.inf, gears.BEAM, ceiling, rest)
    # the same least time and schedule, from fewer states (no state of the programme beat
    # the ceiling); the quick run is no faster
    assert not above
    assert bounded.time == exact.time
    np.testing.assert_array_equal(bounded.schedule, exact.schedule)
    assert bounded.kept < exact.kept
    assert quick.time >= exact.time
    # the lap on the schedule is not faster than the ceiling anywhere, nor its time less
    lap = simulate_lap(trk, vehicle, gears=bounded.schedule + 1)
    speeds = np.roll(lap.speed, -start)
    assert np.all(speeds <= ceiling[:n] + 1e-9)
    assert rest[0] <= lap.lap_time
