"""The spring-mass roll model against results computed by hand, and its effect on the lap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from lapsim.errors import ConfigError
from lapsim.simulate.lap import packed, simulate_lap
from lapsim.vehicle import loads
from lapsim.vehicle.suspension import lateral_transfer_gradients, roll_model
from tests.conftest import GRAVITY, circle_path, point_mass_car

M, H, T = 1000.0, 0.4, 1.6  # the test car's mass [kg], centre of gravity height [m], track [m]


def sprung(*extra: str, front="30 N/mm", rear="30 N/mm", rc_front="0 m", rc_rear="0 m"):
    """The point-mass test car on springs (no bars, roll centres on the ground)."""
    return point_mass_car(
        f"suspension.spring_rate_front={front}",
        f"suspension.spring_rate_rear={rear}",
        f"suspension.roll_centre_height_front={rc_front}",
        f"suspension.roll_centre_height_rear={rc_rear}",
        "suspension.travel=150 mm",
        "suspension.static_travel=70 mm",
        *extra,
    )


def test_roll_angle_and_load_transfer_by_hand():
    # K_i = k t^2 / 2; phi / ay = m h' / (K_f + K_r - m g h'); dF_i = K_i phi / t (rc on ground)
    car = sprung()
    k_axle = 30e3 * T**2 / 2
    grad = M * H / (2 * k_axle - M * GRAVITY * H)
    model = roll_model(car, GRAVITY)
    assert model.stiffness_front == pytest.approx(k_axle)
    assert model.arm == pytest.approx(H)
    assert model.gradient == pytest.approx(grad)
    assert model.transfer_front == pytest.approx(k_axle * grad / T)
    # the roll adds the moment of the displaced weight: more than the rigid body's m h / t
    assert model.transfer_front + model.transfer_rear > M * H / T


def test_roll_centres_and_motion_ratios_and_bars_by_hand():
    # rc 0.05 m front, 0.15 m rear, 50/50: roll axis at 0.10 m under the CG, h' = 0.3 m
    car = sprung(
        "suspension.motion_ratio_front=0.8",
        "suspension.anti_roll_bar_rear=10000",
        rc_front="50 mm",
        rc_rear="150 mm",
    )
    k_f = 30e3 * 0.8**2 * T**2 / 2
    k_r = 30e3 * T**2 / 2 + 10e3
    arm = H - (0.05 + 0.10 * 0.5)
    grad = M * arm / (k_f + k_r - M * GRAVITY * arm)
    c_f = (k_f * grad + M * 0.5 * 0.05) / T
    c_r = (k_r * grad + M * 0.5 * 0.15) / T
    assert lateral_transfer_gradients(car, GRAVITY) == pytest.approx((c_f, c_r))
    p = packed(car).params
    fl, fr, rl, rr = loads.wheel_loads(p, 20.0, 0.0, 8.0)  # left-hand corner
    assert fr - fl == pytest.approx(2 * 8.0 * c_f)
    assert rr - rl == pytest.approx(2 * 8.0 * c_r)
    assert fl + fr + rl + rr == pytest.approx(M * GRAVITY)


def test_without_springs_the_split_is_the_rigid_bodys():
    car = point_mass_car("chassis.roll_stiffness_front=0.7")
    assert lateral_transfer_gradients(car, GRAVITY) == pytest.approx(
        (M * H * 0.7 / T, M * H * 0.3 / T)
    )


def test_stiffer_front_springs_move_the_cornering_limit_as_computed():
    # load-sensitive tyres: the front axle (stiffer) saturates first, at the ay where
    # mu [(1 - k) A + k / Fz0 (A^2 / 2 + 2 (c_f ay)^2)] = m ay / 2, A = m g / 2
    k, mu = -0.2, 1.2
    fz0 = M * GRAVITY / 4
    tyres = (f"tire.load_sensitivity={k}", f"tire.load_ref={fz0!r}")
    soft, stiff = sprung(*tyres), sprung(*tyres, front="60 N/mm")
    axle = M * GRAVITY / 2

    def limit(car):
        c_f, c_r = lateral_transfer_gradients(car, GRAVITY)

        def margin(ay, c):
            return mu * ((1 - k) * axle + k / fz0 * (axle**2 / 2 + 2 * (c * ay) ** 2)) - M * ay / 2

        return min(brentq(margin, 1.0, 20.0, args=(c,), xtol=1e-12) for c in (c_f, c_r))

    radius = 40.0
    laps = [simulate_lap(circle_path(radius), car) for car in (soft, stiff)]
    for lap, car in zip(laps, (soft, stiff), strict=True):
        assert lap.speed_bound == pytest.approx(math.sqrt(limit(car) * radius), rel=1e-7)
    assert laps[1].lap_time > laps[0].lap_time  # the same total grip, worse shared


def test_travel_on_a_circle_by_hand():
    # constant ay: the outer (right) wheels compress by t phi / 2, the inner extend as much
    car = sprung()
    radius = 40.0
    lap = simulate_lap(circle_path(radius), car)
    travel = lap.suspension
    assert travel is not None
    ay = 1.2 * GRAVITY
    phi = roll_model(car, GRAVITY).gradient * ay
    assert travel.roll == pytest.approx(phi, rel=1e-9)
    assert travel.wheels[1] == pytest.approx(T * phi / 2, rel=1e-9)  # front right, outer
    assert travel.wheels[0] == pytest.approx(-T * phi / 2, rel=1e-9)
    assert travel.bump == pytest.approx(0.08)
    columns = lap.to_columns()
    assert columns["travel_fr_m"] == pytest.approx(T * phi / 2, rel=1e-9)
    assert columns["bump_left_m"] == pytest.approx(0.08 - T * phi / 2, rel=1e-9)
    assert lap.summary()["suspension"]["bottoming_length_m"] == 0.0


def test_braking_dives_the_front_by_hand():
    from lapsim.vehicle.suspension import lap_travel

    car = sprung()
    travel = lap_travel(car, np.array([30.0]), np.array([-9.0]), np.array([0.0]), GRAVITY)
    dive = 0.5 * M * 9.0 * H / 2.5 / 30e3
    assert travel.wheels[:, 0] == pytest.approx([dive, dive, -dive, -dive])


def test_soft_springs_bottom_out_and_are_marked():
    car = sprung(front="12 N/mm", rear="12 N/mm")
    lap = simulate_lap(circle_path(40.0), car)
    travel = lap.suspension
    assert travel is not None and travel.bottoming.all()
    front, rear = travel.margins()
    assert front < 0 and rear < 0
    assert lap.summary()["suspension"]["bottoming_length_m"] == pytest.approx(lap.length)


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        (
            ("chassis.roll_stiffness_front=0.6",),
            "chassis.roll_stiffness_front = 0.6 must not be set",
        ),
        (
            ("suspension.static_travel=200 mm",),
            "suspension.static_travel = 0.2 m must be less than",
        ),
        (
            (
                "suspension.roll_centre_height_front=0.5 m",
                "suspension.roll_centre_height_rear=0.5 m",
            ),
            "must lie below the centre of gravity",
        ),
        (
            ("suspension.spring_rate_front=1 N/mm", "suspension.spring_rate_rear=1 N/mm"),
            "must be more than the toppling moment",
        ),
    ],
)
def test_bad_suspensions_are_named(overrides, expected):
    with pytest.raises(ConfigError, match=expected.replace(".", r"\.")):
        sprung(*overrides)


@settings(max_examples=60, deadline=None)
@given(
    k_f=st.floats(10e3, 200e3),
    k_r=st.floats(10e3, 200e3),
    rc_f=st.floats(-0.05, 0.2),
    rc_r=st.floats(-0.05, 0.2),
)
def test_transfer_invariants(k_f, k_r, rc_f, rc_r):
    # the axles' transfer moments add up to m h' K / (K - m g h') + m z_a >= m h, and a stiffer
    # front spring moves transfer to the front
    car = sprung(front=f"{k_f} N/m", rear=f"{k_r} N/m", rc_front=f"{rc_f} m", rc_rear=f"{rc_r} m")
    model = roll_model(car, GRAVITY)
    total = model.transfer_front * T + model.transfer_rear * T
    stiffness = model.stiffness_front + model.stiffness_rear
    expected = M * model.arm * stiffness / (stiffness - M * GRAVITY * model.arm)
    assert total == pytest.approx(expected + M * (H - model.arm), rel=1e-9)
    assert total >= M * H * (1 - 1e-12)
    stiffer = roll_model(
        sprung(
            front=f"{1.2 * k_f} N/m", rear=f"{k_r} N/m", rc_front=f"{rc_f} m", rc_rear=f"{rc_r} m"
        ),
        GRAVITY,
    )
    share = model.transfer_front / (model.transfer_front + model.transfer_rear)
    assert stiffer.transfer_front / (stiffer.transfer_front + stiffer.transfer_rear) > share


@pytest.mark.parametrize("front", ["30 N/mm", "60 N/mm"])
def test_the_optimal_control_sees_the_springs(front):
    # one vehicle model: on a ring the minimum-time line hugs the inner edge at the cornering
    # limit that the springs' split of the load transfer sets (the closed form above)
    from lapsim.optimize.api import optimize_line
    from lapsim.optimize.common import lateral_limits
    from lapsim.optimize.mintime import LIMIT_BUFFER
    from tests.unit.optimize.test_mintime import _ring

    k, mu = -0.2, 1.2
    fz0 = M * GRAVITY / 4
    car = sprung(f"tire.load_sensitivity={k}", f"tire.load_ref={fz0!r}", front=front)
    c_f, c_r = lateral_transfer_gradients(car, GRAVITY)
    axle = M * GRAVITY / 2

    def margin(ay, c):
        return mu * ((1 - k) * axle + k / fz0 * (axle**2 / 2 + 2 * (c * ay) ** 2)) - M * ay / 2

    ay = min(brentq(margin, 1.0, 20.0, args=(c,), xtol=1e-12) for c in (c_f, c_r))
    ring = _ring()
    result = optimize_line(ring, car, "mintime")
    assert result.success, result.message
    radius = 50.0 - (lateral_limits(ring, car)[1] - LIMIT_BUFFER)[0]
    expected = 2 * math.pi * math.sqrt(radius / ay)
    assert result.diagnostics.lap_time_ocp == pytest.approx(expected, rel=2e-3)
    assert result.lap_time == pytest.approx(expected, rel=2e-3)
