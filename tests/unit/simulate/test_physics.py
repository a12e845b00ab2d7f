"""The lap simulation against results computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from lapsim.simulate import braking
from lapsim.simulate.lap import packed, simulate_lap
from lapsim.track.path import Path
from lapsim.vehicle import limits
from tests.conftest import GRAVITY, circle_path, point_mass_car, straight_path


@pytest.mark.parametrize("radius", [15.0, 50.0, 200.0])
def test_circle_speed_and_lap_time(radius):
    # v = sqrt(mu g R), t = 2 pi sqrt(R / (mu g)) with constant friction and no aero
    car = point_mass_car()
    lap = simulate_lap(circle_path(radius), car)
    mu = 1.2
    assert lap.speed == pytest.approx(math.sqrt(mu * GRAVITY * radius), rel=1e-9)
    assert lap.lap_time == pytest.approx(2 * math.pi * math.sqrt(radius / (mu * GRAVITY)), rel=1e-9)
    assert lap.accel_lat == pytest.approx(mu * GRAVITY, rel=1e-9)
    assert set(lap.limit_names) == {"cornering"}


def test_downforce_raises_the_cornering_speed_as_computed():
    # m v^2 / R = mu (m g + 0.5 rho ClA v^2)  =>  v^2 = mu m g / (m / R - 0.5 mu rho ClA)
    car = point_mass_car("aero.lift_area=2.0")
    radius, mu, rho, m = 60.0, 1.2, 1.225, 1000.0
    v = math.sqrt(mu * m * GRAVITY / (m / radius - 0.5 * mu * rho * 2.0))
    lap = simulate_lap(circle_path(radius), car)
    assert lap.speed_bound == pytest.approx(v, rel=1e-9)
    assert lap.speed == pytest.approx(v, rel=1e-9)


def test_load_sensitivity_with_lateral_load_transfer_matches_the_quadratic():
    # symmetric car, Fz0 = static tire load: ay = mu g + 4 mu k h^2 ay^2 / (t^2 g)
    k, h, t, mu = -0.2, 0.4, 1.6, 1.2
    car = point_mass_car(f"tire.load_sensitivity={k}", f"tire.load_ref={1000 * GRAVITY / 4!r}")
    a = 4 * mu * k * h**2 / (t**2 * GRAVITY)
    ay = (1 - math.sqrt(1 - 4 * a * mu * GRAVITY)) / (2 * a)
    radius = 40.0
    lap = simulate_lap(circle_path(radius), car)
    assert ay < mu * GRAVITY
    assert lap.speed == pytest.approx(math.sqrt(ay * radius), rel=1e-7)


def test_drag_limited_top_speed_from_power():
    # P eff = 0.5 rho CdA v^3 on a flat power curve (T = P / w) with ample gearing
    power, cda, rho = 150e3, 0.8, 1.225
    rpm = [1000 + 50 * i for i in range(381)]
    torque = [power / (r * 2 * math.pi / 60) for r in rpm]
    car = point_mass_car(
        f"aero.drag_area={cda}",
        f"engine.torque_curve.speed={rpm}",
        f"engine.torque_curve.torque={torque}",
        "engine.rev_limit=20000rpm",
        "engine.idle_speed=900rpm",
        "transmission.final_drive=1.5",
        "tire.mu_long=3.0",
    )
    v_top = (2 * power / (rho * cda)) ** (1 / 3)
    # a huge closed circle: the flying lap settles at the top speed everywhere
    lap = simulate_lap(circle_path(20000.0, n=4000), car)
    assert lap.speed.max() == pytest.approx(v_top, rel=2e-3)
    assert np.ptp(lap.speed) < 1e-3 * v_top
    # from a standing start the car approaches it from below
    run = simulate_lap(straight_path(20000.0, step=5.0), car)
    assert run.speed.max() <= v_top * (1 + 1e-4)
    assert run.speed[-1] == pytest.approx(v_top, rel=5e-3)


def test_braking_distance_at_constant_deceleration():
    # from v0 at constant deceleration a the car needs v0^2 / (2 a)
    car = point_mass_car("tire.mu_long=3.0")
    pv = packed(car)
    a, v0, step = 8.0, 40.0, 0.25
    length = 200.0
    n = int(length / step) + 1
    curvature = np.zeros(n)
    seg = np.full(n, step)
    seg[-1] = 0.0
    bound = np.full(n, 1e3)
    bound[-1] = 0.0
    back = braking.backward_pass(pv.params, pv.table, curvature, seg, bound, False)
    distance_to_stop = length - np.arange(n) * step
    expected = np.sqrt(2 * a * distance_to_stop)
    assert back == pytest.approx(expected, rel=1e-9, abs=1e-9)
    s_brake = length - np.interp(v0, back[::-1], distance_to_stop[::-1])
    assert length - s_brake == pytest.approx(v0**2 / (2 * a), rel=1e-6)


def test_longitudinal_friction_can_have_a_load_sensitivity_of_its_own():
    # Tyres at half their reference load (load_ref = 2 x the static tyre load): with the lateral
    # sensitivity k = -0.2 shared, mu = 1.2 (1 - k / 2) = 1.32 both ways at the static load;
    # with load_sensitivity_long = 0 braking keeps mu = 1.2 while the corners keep the lateral
    # gain. Braking on a straight with the bias B at the ideal split for 1.2 g (1/2 + mu h / L).
    mu, h, wheelbase, k = 1.2, 0.4, 2.5, -0.2
    ideal = 0.5 + mu * h / wheelbase
    static = 1000.0 * GRAVITY / 4  # tyre load of the 1000 kg test car, 50/50
    common = (
        f"tire.load_sensitivity={k}",
        f"tire.load_ref={2 * static!r}",
        "brakes.max_decel=50",
        f"brakes.bias_front={ideal!r}",
    )
    own = point_mass_car(*common, "tire.load_sensitivity_long=0")
    shared = point_mass_car(*common)
    n, step = 801, 0.25
    curvature, seg = np.zeros(n), np.full(n, step)
    bound = np.full(n, 1e3)
    bound[-1] = 0.0
    decel = {}
    for name, car in (("own", own), ("shared", shared)):
        pv = packed(car)
        back = braking.backward_pass(pv.params, pv.table, curvature, seg, bound, False)
        decel[name] = back[0] ** 2 / (2 * step * (n - 1))
    assert decel["own"] == pytest.approx(mu * GRAVITY, rel=1e-9)
    # shared: each wheel's friction at its own load, with the load transfer of braking:
    # B F / 2 = mu (1 + k (z / Fz0 - 1)) z on a front wheel, z = Fz + F h / (2 L) (rear: 1 - B,
    # z = Fz - F h / (2 L)); the first wheel to lock sets F
    fz0 = 2 * static

    def wheel(force, share, sign):
        z = static + sign * force * h / (2 * wheelbase)
        return mu * (1 + k * (z / fz0 - 1)) * z - share * force / 2

    front = brentq(wheel, 0.0, 1e5, args=(ideal, 1.0), xtol=1e-9)
    rear = brentq(wheel, 0.0, 1e5, args=(1 - ideal, -1.0), xtol=1e-9)
    assert decel["shared"] == pytest.approx(min(front, rear) / 1000.0, rel=1e-9)
    # the corners see the lateral friction alone, the same for both
    radius = 40.0
    assert simulate_lap(circle_path(radius), own).speed == pytest.approx(
        simulate_lap(circle_path(radius), shared).speed, rel=1e-12
    )
    assert own.tire.load_factor(static, longitudinal=True) == 1.0
    assert own.tire.load_factor(static) == pytest.approx(1.1)
    assert shared.tire.load_factor(static, longitudinal=True) == pytest.approx(1.1)


def test_braking_into_a_corner_starts_where_hand_computed():
    # a straight, then a circle of radius R: brake from the peak at a = 8 m/s^2 to sqrt(mu g R)
    car = point_mass_car("tire.mu_long=3.0")
    radius, mu, a = 30.0, 1.2, 8.0
    step = 0.5
    straight = np.arange(0.0, 400.0, step)
    arc = np.arange(step, radius * math.pi, step)
    x = np.concatenate([straight, 400.0 + radius * np.sin(arc / radius)])
    y = np.concatenate([np.zeros_like(straight), radius * (1 - np.cos(arc / radius))])
    curv = np.concatenate([np.zeros_like(straight), np.full(arc.shape, 1.0 / radius)])
    lap = simulate_lap(Path.from_arrays(x, y, curv, closed=False), car)
    v_corner = math.sqrt(mu * GRAVITY * radius)
    peak = int(np.argmax(lap.speed))
    braking = np.flatnonzero(np.asarray(lap.limit_names) == "braking")
    assert braking.size and braking[0] >= peak
    distance = lap.distance[straight.size] - lap.distance[peak]
    assert distance == pytest.approx((lap.speed[peak] ** 2 - v_corner**2) / (2 * a), abs=2 * step)
    assert np.all(lap.speed <= lap.speed_bound * (1 + 1e-12))
    assert lap.brake[braking].max() == pytest.approx(1.0)


def _two_gear_car(shift_time: float):
    return point_mass_car(
        "transmission.gear_ratios=[2.0, 1.0]",
        "transmission.final_drive=3.0",
        f"transmission.shift_time={shift_time}s",
        "tire.mu_long=3.0",
    )


def test_a_shift_costs_the_shift_time_without_drive_torque():
    # no drag: during the shift the speed stays at v0; after it the run is the same, delayed:
    # the loss at the finish is t_s (1 - v0 / v_end)
    ts = 0.3
    slow = simulate_lap(straight_path(600.0, step=0.25), _two_gear_car(ts))
    fast = simulate_lap(straight_path(600.0, step=0.25), _two_gear_car(0.0))
    i = np.flatnonzero(slow.shift != 0)
    assert i.size > 1
    # every step of the shift coasts but the last, which drives in the new gear for the time
    # the shift leaves of it
    coasting, last = i[:-1], i[-1]
    assert np.all(slow.engine_torque[coasting] == 0.0)
    assert np.all(slow.throttle[coasting] == 0.0)
    assert np.ptp(slow.speed[i]) < 1e-9
    assert slow.throttle[last] == 1.0
    step_time = slow.time[last + 1] - slow.time[last]
    assert slow.shift_elapsed[last] < ts < slow.shift_elapsed[last] + step_time
    v0, v_end = slow.speed[i[0]], fast.speed[-1]
    assert slow.lap_time - fast.lap_time == pytest.approx(ts * (1 - v0 / v_end), rel=1e-2)


@pytest.mark.parametrize("step", [0.1, 0.5, 2.0])
def test_a_shift_lasts_its_time_whatever_the_spacing_of_the_points(step):
    # a shift of 30 ms is shorter than one step at 2 m; it still costs t_s (1 - v0 / v_end)
    ts = 0.03
    slow = simulate_lap(straight_path(600.0, step=step), _two_gear_car(ts))
    fast = simulate_lap(straight_path(600.0, step=step), _two_gear_car(0.0))
    v0 = slow.speed[np.flatnonzero(slow.shift != 0)[0]]
    expected = ts * (1 - v0 / fast.speed[-1])
    assert slow.lap_time - fast.lap_time == pytest.approx(expected, rel=0.02)


def test_the_lap_time_grows_smoothly_with_the_shift_time():
    # steps of 1 ms in shift time, far below a step's 20 ms: each costs time, none a jump
    path = straight_path(600.0, step=1.0)
    times = [simulate_lap(path, _two_gear_car(ts)).lap_time for ts in np.arange(0.1, 0.15, 1e-3)]
    gains = np.diff(times)
    assert np.all(gains > 0.0)
    assert gains.max() < 2.0 * gains.min()


def test_the_rev_limit_caps_the_speed_in_each_gear():
    car = _two_gear_car(0.1)
    run = simulate_lap(straight_path(1500.0, step=0.5), car)
    radius, rev = 0.3, 8000 * 2 * math.pi / 60
    for gear, ratio in ((1, 6.0), (2, 3.0)):
        in_gear = run.gear == gear
        assert run.speed[in_gear].max() <= rev * radius / ratio * (1 + 1e-12)
    assert run.rpm.max() <= 8000 * (1 + 1e-9)
    # the single-gear car tops out at the rev limit: v = w_max r / i
    single = simulate_lap(straight_path(3000.0, step=1.0), point_mass_car("tire.mu_long=3.0"))
    assert single.speed.max() == pytest.approx(rev * radius / 4.0, rel=1e-12)
    assert "rev limit" in single.limit_names


def test_traction_limit_of_a_rear_driven_car_with_load_transfer():
    # F = mu (Fz_r + F h / L) at standstill, no aero => F = mu Fz_r / (1 - mu h / L)
    car = point_mass_car("transmission.driven_axle=rear", "tire.mu_long=1.2")
    pv = packed(car)
    m, mu, h, wb = 1000.0, 1.2, 0.4, 2.5
    fz_rear = 0.5 * m * GRAVITY
    expected = mu * fz_rear / (1 - mu * h / wb)
    got = limits.traction_capacity(pv.params, 0.0, 0.0, (1.0, 1.0), 0.0)
    assert got == pytest.approx(expected, rel=1e-9)
    front = packed(point_mass_car("transmission.driven_axle=front"))
    assert limits.traction_capacity(front.params, 0.0, 0.0, (1.0, 1.0), 0.0) == pytest.approx(
        mu * fz_rear / (1 + mu * h / wb), rel=1e-9
    )


def test_with_an_open_differential_the_inner_wheel_spins_first():
    # rear drive on a circle below the cornering limit: each rear wheel takes half the drive
    # force, so the inner one, unloaded by the roll moment, sets it:
    # F / 2 = e mu (Fz_r / 2 + F h / (2 L) - m ay h / (2 t)),  e = sqrt(1 - u^2),
    # u = (m ay / 2) / (mu (Fz_r + F h / L))  (the rear axle's half of the lateral force)
    car = point_mass_car("transmission.driven_axle=rear")
    p = packed(car).params
    m, mu, h, wb, track = 1000.0, 1.2, 0.4, 2.5, 1.6
    radius, v = 40.0, 15.0
    ay = v * v / radius

    def slack(force):
        rear = 0.5 * m * GRAVITY + force * h / wb
        usage = 0.5 * m * ay / (mu * rear)
        inner = 0.5 * rear - m * ay * h * 0.5 / track
        return math.sqrt(1 - usage**2) * mu * inner - 0.5 * force

    expected = brentq(slack, 0.0, 2e4, xtol=1e-10)
    got = limits.traction_capacity(p, v, v * v / radius, (1.0, 1.0), 0.0)
    assert got == pytest.approx(expected, rel=1e-9)
    # the same on a straight: both wheels alike, the whole axle
    assert limits.traction_capacity(p, v, 0.0, (1.0, 1.0), 0.0) == pytest.approx(
        mu * 0.5 * m * GRAVITY / (1 - mu * h / wb), rel=1e-9
    )


def test_the_axle_that_saturates_first_sets_the_cornering_speed():
    # yaw balance: the front axle gives m ay b / L = m ay w_f of the lateral force. Without load
    # sensitivity an axle's capacity is mu Fz, so with downforce shared 30/70 on a car weighted
    # 50/50 the front saturates first: m v^2 w_f / R = mu (m g w_f + q ClA a_f v^2)
    lift, rho, mu, m, radius = 2.0, 1.225, 1.2, 1000.0, 60.0
    car = point_mass_car(f"aero.lift_area={lift}", "aero.balance_front=0.3")
    q = 0.5 * rho * lift
    v_front = math.sqrt(mu * m * GRAVITY * 0.5 / (m * 0.5 / radius - mu * q * 0.3))
    v_rear = math.sqrt(mu * m * GRAVITY * 0.5 / (m * 0.5 / radius - mu * q * 0.7))
    assert v_front < v_rear
    lap = simulate_lap(circle_path(radius), car)
    assert lap.speed_bound == pytest.approx(v_front, rel=1e-9)
    # the same downforce shared as the weight: both axles at once, the point-mass figure
    even = simulate_lap(circle_path(radius), point_mass_car(f"aero.lift_area={lift}"))
    assert even.speed_bound == pytest.approx(
        math.sqrt(mu * m * GRAVITY / (m / radius - mu * q)), rel=1e-9
    )


def test_more_roll_stiffness_on_an_axle_costs_that_axle_grip():
    # with a negative load sensitivity the axle that takes more of the roll moment loses more
    # grip: the front (roll share 0.7) saturates first, at the ay where
    # mu [(1 - k) A + k / Fz0 (A^2 / 2 + 2 T^2)] = m ay / 2, A = m g / 2, T = m ay h 0.7 / t
    k, h, track, mu, m = -0.2, 0.4, 1.6, 1.2, 1000.0
    fz0 = m * GRAVITY / 4
    car = point_mass_car(
        f"tire.load_sensitivity={k}", f"tire.load_ref={fz0!r}", "chassis.roll_stiffness_front=0.7"
    )
    axle = m * GRAVITY / 2

    def margin(ay, share):
        transfer = m * ay * h * share / track
        capacity = mu * ((1 - k) * axle + k / fz0 * (axle**2 / 2 + 2 * transfer**2))
        return capacity - m * ay / 2

    ay_front = brentq(margin, 1.0, 20.0, args=(0.7,), xtol=1e-12)
    ay_rear = brentq(margin, 1.0, 20.0, args=(0.3,), xtol=1e-12)
    assert ay_front < ay_rear
    radius = 40.0
    lap = simulate_lap(circle_path(radius), car)
    assert lap.speed_bound == pytest.approx(math.sqrt(ay_front * radius), rel=1e-7)


def test_load_transfer_formulas():
    from lapsim.vehicle.loads import lateral_load_transfer, longitudinal_load_transfer

    assert longitudinal_load_transfer(800.0, 5.0, 0.3, 2.0) == pytest.approx(800 * 5 * 0.3 / 2)
    # signed: a left-hand corner (ay > 0) loads the right wheels
    assert lateral_load_transfer(800.0, -10.0, 0.3, 1.5, 0.6) == pytest.approx(
        -800 * 10 * 0.3 * 0.6 / 1.5
    )


def test_friction_ellipse_leaves_no_braking_at_the_cornering_limit():
    car = point_mass_car()
    p = packed(car).params
    radius = 50.0
    v = math.sqrt(1.2 * GRAVITY * radius)
    assert limits.brake_capacity(p, v, v * v / radius, (1.0, 1.0), 0.0) == pytest.approx(
        0.0, abs=1e-6
    )
    # part way: braking moves load to the front, so the rear axle's lateral use grows with the
    # brake force F; with 50 % bias each rear wheel takes F / 4 and the inner one locks first:
    # F / 4 = e mu (Fz_r / 2 - F h / (2 L) - m ay h / (2 t)), e = sqrt(1 - u^2),
    # u = (m ay / 2) / (mu (Fz_r - F h / L))
    m, mu, h, wb, track = 1000.0, 1.2, 0.4, 2.5, 1.6
    speed = v * math.sqrt(0.6)
    ay = speed**2 / radius

    def slack(force):
        rear = 0.5 * m * GRAVITY - force * h / wb
        usage = 0.5 * m * ay / (mu * rear)
        inner = 0.5 * rear - m * ay * h * 0.5 / track
        return math.sqrt(max(1 - usage**2, 0.0)) * mu * inner - 0.25 * force

    expected = brentq(slack, 0.0, 8000.0, xtol=1e-10)
    part = limits.brake_capacity(p, speed, speed * speed / radius, (1.0, 1.0), 0.0)
    assert part == pytest.approx(expected, rel=1e-9)
    # ideal bias for that deceleration: the brakes' own 8 kN limit holds
    ideal = packed(point_mass_car("brakes.bias_front=0.7", "tire.mu_long=3.0")).params
    assert limits.brake_capacity(
        ideal, speed, speed * speed / radius, (1.0, 1.0), 0.0
    ) == pytest.approx(8000.0, rel=1e-12)


def test_slip_drag_is_the_lateral_force_times_the_slip_angle():
    # a car with a Magic Formula: in a steady corner each axle's tyres slip at the angle where
    # they give the axle's share of the lateral force, which costs F a of drive
    from lapsim.io.vehicle_files import load_vehicle
    from lapsim.vehicle.loads import lateral_force_split, resistance
    from lapsim.vehicle.tire import magic_formula_slip

    car = load_vehicle("tum-research-car")
    p, t = packed(car)
    mf = car.tire.magic_formula
    for speed, radius in ((20.0, 60.0), (45.0, 250.0)):
        ay = speed**2 / radius
        margins = limits.axle_lateral_margins(p, speed, 0.0, ay, (1.0, 1.0))
        needs = lateral_force_split(p, p.mass * ay)
        slip = [
            float(
                magic_formula_slip(
                    np.array([need / (need + margin)]), mf.B, mf.C, mf.E, largest=1.0
                )[0]
            )
            for need, margin in zip(needs, margins, strict=True)
        ]
        expected = resistance(p, speed) + needs[0] * slip[0] + needs[1] * slip[1]
        got = limits.cornering_resistance(p, t, speed, ay, (1.0, 1.0))
        assert got == pytest.approx(expected, rel=2e-3)  # the slip angles: a 257-point table
        assert got > resistance(p, speed) * 1.05
    # no Magic Formula: no slip model, no slip drag
    formula = packed(load_vehicle("formula"))
    assert limits.cornering_resistance(formula.params, formula.table, 30.0, 18.0, (1.0, 1.0)) == (
        resistance(formula.params, 30.0)
    )
