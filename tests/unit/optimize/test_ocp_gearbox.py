"""The gearbox of ``mintime``'s optimal control: the gear's force and rev limit, the shift's
torque cut and the torque lag against hand-computed runs and the lap simulation's kernel."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lapsim.optimize import ocp_gearbox as og
from lapsim.optimize import ocp_models as om
from lapsim.optimize.api import optimize_line
from lapsim.optimize.ocp_gearbox import GridSchedule, schedule_on_grid
from lapsim.simulate.lap import simulate_lap
from lapsim.track.track import Track
from lapsim.vehicle.params import pack_vehicle
from lapsim.vehicle.response import torque_build_up
from tests.conftest import point_mass_car

#: The point-mass test car with two gears: 300 N m through overall ratios 6 and 4 on a 0.3 m
#: wheel, 1000 kg, no drag or rolling resistance: 6 kN in first gear up to its rev limit
#: (8000 rpm) at 41.89 m/s, 4 kN in second up to 62.83 m/s.
TWO_GEARS = ("transmission.gear_ratios=[1.5, 1.0]",)
MASS, FORCE_1, FORCE_2 = 1000.0, 6000.0, 4000.0
V_REV_1 = 8000 * 2 * math.pi / 60 * 0.3 / 6
V_REV_2 = V_REV_1 * 1.5


def _straight(length: float, step: float = 1.0) -> Track:
    s = np.arange(0.0, length + 0.5 * step, step)
    return Track(
        name="straight",
        closed=False,
        step=step,
        x=s,
        y=np.zeros_like(s),
        width_left=np.full(s.size, 4.0),
        width_right=np.full(s.size, 4.0),
    )


def _straight_time(v0: float, length: float, shift_time: float) -> float:
    """Hand-computed time of the two-gear car on a straight from ``v0``: first gear to its
    rev limit, a shift coasting at that speed (no drag), second gear to its rev limit, then
    on the limiter. [s]"""
    t1, s1 = (V_REV_1 - v0) / (FORCE_1 / MASS), (V_REV_1**2 - v0**2) / (2 * FORCE_1 / MASS)
    s_shift = V_REV_1 * shift_time
    t2 = (V_REV_2 - V_REV_1) / (FORCE_2 / MASS)
    s2 = (V_REV_2**2 - V_REV_1**2) / (2 * FORCE_2 / MASS)
    return t1 + shift_time + t2 + (length - s1 - s_shift - s2) / V_REV_2


@pytest.fixture(scope="module")
def straight_runs():
    track = _straight(600.0, 0.5)  # the trapezoidal rule on dt/ds = 1/v from 1 m/s: 0.03 %
    runs = {}
    for shift in (0.2, 0.0):
        car = point_mass_car(*TWO_GEARS, f"transmission.shift_time={shift} s")
        runs[shift] = optimize_line(track, car, "mintime", step=0.5)
    return runs


def test_on_a_straight_each_gear_drives_to_its_rev_limit_and_the_shift_coasts(straight_runs):
    # the optimal control from 1 m/s, the lap simulation from rest, both on the hand-computed
    # run: 6 kN to 41.89 m/s, 0.2 s coasting, 4 kN to 62.83 m/s, the limiter to the end
    result = straight_runs[0.2]
    assert result.success, result.message
    d = result.diagnostics
    assert d.shifts == 1 and d.schedule == "stable"
    assert d.lap_time_ocp == pytest.approx(_straight_time(om.SPEED_MIN, 600.0, 0.2), rel=1e-3)
    assert result.lap_time == pytest.approx(_straight_time(0.0, 600.0, 0.2), rel=1e-3)
    lap = result.lap  # the shift begins on the limiter of first gear
    assert lap.speed.max() == pytest.approx(V_REV_2, rel=1e-9)
    assert lap.speed[np.argmax(lap.shift != 0)] == pytest.approx(V_REV_1, rel=1e-9)


def test_a_shift_costs_the_optimal_control_what_it_costs_the_kernel(straight_runs):
    # 0.2 s coasting at 41.89 m/s instead of accelerating at 4 m/s^2: the hand-computed cost
    # is 0.2 s less the time the coasted 8.4 m take at the end, on the limiter
    expected = 0.2 - V_REV_1 * 0.2 / V_REV_2
    track = _straight(600.0, 0.5)
    sim = [
        simulate_lap(track, point_mass_car(*TWO_GEARS, f"transmission.shift_time={t} s"))
        for t in (0.2, 0.0)
    ]
    assert sim[0].lap_time - sim[1].lap_time == pytest.approx(expected, abs=1e-4)
    ocp = straight_runs[0.2].diagnostics.lap_time_ocp - straight_runs[0.0].diagnostics.lap_time_ocp
    assert ocp == pytest.approx(expected, abs=1e-3)


def test_the_kernels_shift_lands_on_the_grid_as_its_coasting_distance():
    # the lap simulation of the straight at 0.5 m, its schedule on a grid at 2 m: first gear
    # to the shift, second after it, and the cells' coasting shares add up to the distance
    # the kernel coasts (v T, at constant speed without drag)
    car = point_mass_car(*TWO_GEARS)
    track = _straight(600.0, 0.5)
    lap = simulate_lap(track, car)
    grid = np.arange(0.0, 600.0 + 1e-9, 2.0)
    schedule = schedule_on_grid(lap, grid, grid, 600.0, 0.2)
    assert schedule.shifts == 1 and not schedule.closed
    start = lap.distance[np.argmax(lap.shift != 0)]  # on the limiter, 146.2 m from rest
    assert start == pytest.approx(V_REV_1**2 / (2 * FORCE_1 / MASS), abs=0.5)
    assert np.all(schedule.gear[grid < start - 1.0] == 0)
    assert np.all(schedule.gear[grid > start + 1.0] == 1)
    coasted = V_REV_1 * 0.2
    width = np.diff(np.concatenate([[0.0], grid[:-1] + 1.0, [600.0]]))  # half cells at the ends
    assert np.sum(schedule.coast * width) == pytest.approx(coasted, abs=0.01)
    touched = (grid + 1.0 > start) & (grid - 1.0 < start + coasted)  # cells [s - 1, s + 1]
    assert np.all((schedule.coast > 0) == touched)
    assert schedule.speed == pytest.approx(np.interp(grid, lap.distance, lap.speed))


def _numbers(fn, *values):
    symbols = [ca.SX.sym(f"a{i}") for i in range(len(values))]
    out = ca.Function("f", symbols, fn(*symbols)).call([float(v) for v in values])
    return [float(v) for v in out]


@pytest.mark.parametrize("coast", [0.0, 0.4])
def test_the_lagged_drive_force_is_the_torque_build_up_of_the_delivered_torque(coast):
    # STI in third gear at 20 m/s: from a delivered torque T0 the drive force may reach
    # (1 - c) F(T0 + (T_f - T0) b) with b the kernel's build-up over the cell's time in gear;
    # the next station is delivered the torque used (a brake cuts it: max(T, 0) there)
    from lapsim.io.vehicle_files import load_vehicle

    pm = om.PointMass.from_vehicle(load_vehicle("subaru-wrx-sti-2010"))
    box, p, t = pm.gearbox, pm.params, pm.tables
    schedule = GridSchedule(
        np.array([2]), np.array([coast]), np.array([False]), np.array([20.0]), np.array([0.1])
    )
    data = {k: float(v[0]) for k, v in box.data(schedule).items()}
    ratio = t.ratios[2]
    w = 20.0 * ratio / p.wheel_radius
    build = torque_build_up(p, 0.1 * (1 - coast), w)
    assert data["build_up"] == pytest.approx(build, rel=1e-12)
    full = float(box.full_torque(w))  # the spline through the table (within 2e-3 of it)
    assert full == pytest.approx(np.interp(w, t.curve_speed, t.curve_torque), rel=2e-3)
    conv = ratio * p.efficiency / p.wheel_radius

    def worst(fx, tq, tq_next):
        cons = box.constraints(20.0, fx, {"tq": tq, "tq_next": tq_next}, data, pm.weight)
        return [c for c, _, _ in cons]

    t0 = 50.0
    delivered = float(box.delivered(t0, np))  # max(T0, 0), rounded at 0
    assert delivered == pytest.approx(t0, rel=2e-3)
    limit = (1 - coast) * conv * (delivered + (full - delivered) * build)
    used = limit / conv
    kept = coast * t0 + used
    below = _numbers(lambda f: worst(f, t0, kept), limit * (1 - 1e-6))
    above = _numbers(lambda f: worst(f, t0, kept), limit * (1 + 1e-4))
    assert max(below[:2]) <= 0.0 < above[1]
    assert below[2] == pytest.approx(0.0, abs=1e-6)  # tq_next = the torque kept and used
    # a brake leaves no torque: the next station builds up from 0
    # (to within the rounding of max(T, 0): width^2 / (4 |T|), 0.02 N m here)
    width = og.TORQUE_SMOOTHING * box.torque_max
    cut = _numbers(lambda x: [box.delivered(x)], -200.0)[0]
    assert 0.0 < cut <= width**2 / 800.0 * (1 + 1e-9)


@settings(max_examples=60, deadline=None)
@given(
    shift=st.integers(5, 40),
    move=st.integers(-2, 2),
    far=st.integers(3, 10),
    closed=st.booleans(),
)
def test_schedules_match_when_each_shift_moves_by_at_most_two_stations(shift, move, far, closed):
    def schedule(*shifts):
        gear = np.zeros(60, dtype=np.int64)
        for k, at in enumerate(shifts):
            gear[at:] = k + 1
        n = len(gear)
        return GridSchedule(gear, np.zeros(n), np.zeros(n, bool), np.ones(n), np.ones(n), closed)

    base = schedule(shift, shift + 12)
    assert base.matches(schedule(shift + move, shift + 12))
    assert not base.matches(schedule(shift + far, shift + 12), stations=far - 1)
    assert not base.matches(schedule(shift, shift + 12, shift + 14))  # one shift more
    assert base.matches(base, stations=0)


def test_a_car_without_lag_has_no_torque_variables():
    box = og.Gearbox.from_packed(pack_vehicle(point_mass_car()))
    assert not box.lags and box.variables == () and box.links == ()


# --- the rounds: a stop in a later round keeps the best line found -------------------------


@pytest.mark.usefixtures("sigint_raises_keyboard_interrupt")
def test_ctrl_c_in_a_later_round_returns_the_fastest_line_of_the_rounds_before():
    # fsg with the FSAE car takes two rounds (the schedule of the first round's line differs
    # from the warm start's); Ctrl-C in the second keeps the first round's line, which the
    # lap simulation drives faster than the start
    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle

    track, car = load_track("fsg"), load_vehicle("fsae")
    seen = []

    def progress(info):
        seen.append(info["message"])
        if info["message"].startswith("point mass round 2") and info["iteration"] == 3:
            raise KeyboardInterrupt

    result = optimize_line(track, car, "mintime", progress=progress)
    assert result.status == "interrupted" and not result.success
    assert "round 2" in result.message and "returning" in result.message
    d = result.diagnostics
    assert d.rounds == 2 and d.schedule == "stopped"
    first = d.round_lap_times[0]
    assert result.lap_time <= min(first, d.lap_time_start) + 1e-9
    assert any(m.startswith("point mass round 1: IPOPT iteration") for m in seen)


def test_on_the_optimal_schedule_the_rounds_drive_the_least_time_schedule(straight_runs):
    # gears="optimal": the lap simulation of each round's line drives the least-time schedule
    # of the exact programme; on the straight it is the driver model's (first gear to its rev
    # limit, 6 kN beating 4 kN all the way), so the same hand-computed run
    from lapsim.simulate.gears import least_time_schedule

    track = _straight(600.0, 0.5)
    car = point_mass_car(*TWO_GEARS, "transmission.shift_time=0.2 s")
    result = optimize_line(track, car, "mintime", step=0.5, gears="optimal")
    assert result.success, result.message
    d = result.diagnostics
    assert d.gears == "optimal" and d.shifts == 1 and d.schedule == "stable"
    assert d.lap_time_ocp == pytest.approx(_straight_time(om.SPEED_MIN, 600.0, 0.2), rel=1e-3)
    assert result.lap_time == pytest.approx(_straight_time(0.0, 600.0, 0.2), rel=1e-3)
    np.testing.assert_array_equal(result.lap.gear, least_time_schedule(result.path, car).gears)
    # the returned lap (the round's own, not driven again) is the lap of the returned line
    again = simulate_lap(result.path, car, gears="optimal")
    assert result.lap_time == again.lap_time
    np.testing.assert_array_equal(result.lap.speed, again.speed)
    assert result.lap_time <= straight_runs[0.2].lap_time + 1e-9
