"""The lap simulation against results computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lapsim.simulate import kernel
from lapsim.simulate.lap import packed, simulate_lap
from lapsim.track.path import Path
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
    back = kernel.backward_pass(
        pv.params, curvature, seg, bound, False, pv.grip_speed, pv.grip_value
    )
    distance_to_stop = length - np.arange(n) * step
    expected = np.sqrt(2 * a * distance_to_stop)
    assert back == pytest.approx(expected, rel=1e-9, abs=1e-9)
    s_brake = length - np.interp(v0, back[::-1], distance_to_stop[::-1])
    assert length - s_brake == pytest.approx(v0**2 / (2 * a), rel=1e-6)


def test_longitudinal_friction_can_have_a_load_sensitivity_of_its_own():
    # Tyres at half their reference load (load_ref = 2 x the static tyre load): with the lateral
    # sensitivity k = -0.2 shared, mu = 1.2 (1 - k / 2) = 1.32 both ways; with
    # load_sensitivity_long = 0 braking keeps mu = 1.2 while the corners keep the lateral gain.
    # Braking on a straight with the bias B at the ideal split for 1.2 g (1/2 + mu h / L) is
    # bounded by front lock-up, B a <= mu g (1/2 + a h / (g L)), and rear lock-up,
    # (1 - B) a <= mu g (1/2 - a h / (g L)), as the friction coefficient sees the static load.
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
        back = kernel.backward_pass(
            pv.params, curvature, seg, bound, False, pv.grip_speed, pv.grip_value
        )
        decel[name] = back[0] ** 2 / (2 * step * (n - 1))
    assert decel["own"] == pytest.approx(mu * GRAVITY, rel=1e-9)
    mu_shared = mu * (1 - 0.5 * k)
    hl = h / wheelbase
    front = 0.5 * mu_shared * GRAVITY / (ideal - mu_shared * hl)
    rear = 0.5 * mu_shared * GRAVITY / (1 - ideal + mu_shared * hl)
    assert decel["shared"] == pytest.approx(min(front, rear), rel=1e-9)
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
    shifting = slow.shift != 0
    assert shifting.any()
    assert np.all(slow.engine_torque[shifting] == 0.0)
    assert np.all(slow.throttle[shifting] == 0.0)
    assert np.ptp(slow.speed[shifting]) < 1e-9
    i = np.flatnonzero(shifting)
    duration = slow.time[i[-1] + 1] - slow.time[i[0]]
    assert duration == pytest.approx(ts, abs=0.25 / slow.speed[i[0]] + 1e-9)
    v0, v_end = slow.speed[i[0]], fast.speed[-1]
    assert slow.lap_time - fast.lap_time == pytest.approx(ts * (1 - v0 / v_end), rel=0.03)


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
    got = kernel.traction_capacity(pv.params, 0.0, 0.0, 1.0)
    assert got == pytest.approx(expected, rel=1e-12)
    front = packed(point_mass_car("transmission.driven_axle=front"))
    assert kernel.traction_capacity(front.params, 0.0, 0.0, 1.0) == pytest.approx(
        mu * fz_rear / (1 + mu * h / wb), rel=1e-12
    )


def test_load_transfer_formulas():
    from lapsim.vehicle.loads import lateral_load_transfer, longitudinal_load_transfer

    assert longitudinal_load_transfer(800.0, 5.0, 0.3, 2.0) == pytest.approx(800 * 5 * 0.3 / 2)
    assert lateral_load_transfer(800.0, -10.0, 0.3, 1.5, 0.6) == pytest.approx(
        800 * 10 * 0.3 * 0.6 / 1.5
    )


def test_friction_ellipse_leaves_no_braking_at_the_cornering_limit():
    car = point_mass_car()
    pv = packed(car)
    radius = 50.0
    v = math.sqrt(1.2 * GRAVITY * radius)
    assert kernel.brake_capacity(pv.params, v, 1 / radius, 1.0) == pytest.approx(0.0, abs=1e-6)
    part = kernel.brake_capacity(pv.params, v * math.sqrt(0.6), 1 / radius, 1.0)
    # lateral demand 0.6 of the capacity leaves e = sqrt(1 - 0.36) = 0.8 of the braking grip;
    # with 50 % front bias the rear axle locks first: 0.5 F = e mu (Fz_r - F h / L)
    e_mu, hl, fz_rear = 0.8 * 1.2, 0.4 / 2.5, 0.5 * 1000 * GRAVITY
    assert part == pytest.approx(e_mu * fz_rear / (0.5 + e_mu * hl), rel=1e-9)
    # ideal bias for that deceleration: the brakes' own 8 kN limit holds
    ideal = packed(point_mass_car("brakes.bias_front=0.7"))
    assert kernel.brake_capacity(
        ideal.params, v * math.sqrt(0.6), 1 / radius, 1.0
    ) == pytest.approx(8000.0, rel=1e-12)


def test_kernel_tire_sums_equal_the_reference_tire_model():
    # the kernel inlines the tire model without divisions; it must agree with lapsim.vehicle
    from lapsim.vehicle.loads import lateral_load_transfer
    from lapsim.vehicle.tire import axle_force_capacity, friction_coefficient

    car = load_vehicle_any("formula")
    pv = packed(car)
    p = pv.params
    ch, tire = car.chassis, car.tire
    share = ch.weight_dist_front if ch.roll_stiffness_front is None else ch.roll_stiffness_front
    for speed, ay, gfac in [
        (0.0, 0.0, 1.0),
        (30.0, 25.0, 0.97),
        (80.0, 45.0, 1.02),
        (10.0, 12.0, 1.0),
    ]:
        front, rear = kernel.axle_loads(p, speed)
        m, h = car.mass, ch.cg_height
        ref = axle_force_capacity(
            tire.mu_lat,
            front,
            lateral_load_transfer(m, ay, h, ch.track_front, share),
            tire.load_ref,
            tire.load_sensitivity,
            gfac,
        ) + axle_force_capacity(
            tire.mu_lat,
            rear,
            lateral_load_transfer(m, ay, h, ch.track_rear, 1 - share),
            tire.load_ref,
            tire.load_sensitivity,
            gfac,
        )
        assert kernel.lateral_capacity(p, speed, ay, gfac) == pytest.approx(ref, rel=1e-12)
        assert kernel._tire_mu_long(p, tire.mu_long * gfac, 0.5 * front) == pytest.approx(
            friction_coefficient(
                tire.mu_long, 0.5 * front, tire.load_ref, tire.load_sensitivity_longitudinal, gfac
            ),
            rel=1e-12,
        )


def load_vehicle_any(name):
    from lapsim.io.vehicle_files import load_vehicle

    return load_vehicle(name)
