"""``mintime``: the optimal control line, its physics against the lap simulation's, failures."""

from __future__ import annotations

import math
import os
import signal

import casadi as ca
import numpy as np
import pytest
from scipy.spatial import cKDTree

from lapsim.errors import LapsimError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize import ocp_models as om
from lapsim.optimize.api import optimize_line
from lapsim.optimize.common import lambda_limits, lambda_to_offset, lateral_limits
from lapsim.optimize.mintime import LIMIT_BUFFER
from lapsim.optimize.ocp_gearbox import GridSchedule
from lapsim.simulate import driving
from lapsim.track.track import Track
from lapsim.vehicle import limits, loads
from lapsim.vehicle.params import pack_vehicle
from lapsim.vehicle.powertrain import drive_force_envelope, gear_force
from lapsim.vehicle.table import speed_grip
from lapsim.vehicle.tire import magic_formula, magic_formula_slip, tire_grip
from tests.conftest import GRAVITY, point_mass_car

CARS = ["formula", "fsae", "subaru-wrx-sti-2010", "tum-research-car"]


def _ring(radius=50.0, half_width=5.0, stations=157) -> Track:
    theta = np.linspace(0.0, 2.0 * np.pi, stations, endpoint=False)
    return Track(
        name="ring",
        closed=True,
        step=2.0 * np.pi * radius / stations,
        x=radius * np.cos(theta),
        y=radius * np.sin(theta),
        width_left=np.full(stations, half_width),
        width_right=np.full(stations, half_width),
    )


def _numeric(expr_fn, *args):
    """Evaluate a model function (CasADi expressions) at numbers."""
    symbols = [ca.SX.sym(f"a{i}") for i in range(len(args))]
    out = expr_fn(*symbols)
    outs = list(out) if isinstance(out, (list, tuple)) else [out]
    values = ca.Function("f", symbols, outs).call([float(a) for a in args])
    return [float(v) for v in values]


# --- the point-mass model states the lap simulation's limits ------------------------------


#: The STI with its rear tyres at a pressure of their own (per-axle grip factors).
PER_AXLE = ["tire.pressure=34psi", "tire.pressure_rear=19psi"]


@pytest.mark.parametrize(
    ("name", "overrides"), [(name, []) for name in CARS] + [("subaru-wrx-sti-2010", PER_AXLE)]
)
def test_point_mass_grip_constraints_bind_at_the_kernels_limits(name, overrides):
    # one physics: the kernel's largest brake and drive forces are exactly where the optimal
    # control's wheel constraints become active (the same lapsim.vehicle functions, solved by
    # the kernel, stated as constraints by the optimal control)
    pm = om.PointMass.from_vehicle(load_vehicle(name, overrides))
    p, t = pack_vehicle(load_vehicle(name, overrides))
    for v, kappa in [(8.0, 0.05), (25.0, 0.01), (45.0, -0.004), (60.0, 0.0015), (30.0, 0.0)]:
        if v >= pm.speed_cap:
            continue
        ay = v * v * kappa
        gfac = speed_grip(p, t, v)
        res = limits.cornering_resistance(p, t, v, abs(ay), gfac)
        assert _numeric(lambda s, a, g=gfac: pm.cornering_resistance(s, a, g), v, ay)[0] == (
            pytest.approx(res, rel=2e-3)
        )  # the slip angles: a spline of the kernel's table

        def worst(fd, fb, v=v, ay=ay, gfac=gfac, res=res):
            return max(
                _numeric(
                    lambda s, a, d, b: om.grip_constraints(pm, s, a, d, b, gfac, res), v, ay, fd, fb
                )
            )

        brake = limits.brake_capacity(p, v, abs(ay), gfac, res)
        traction = limits.traction_capacity(p, v, abs(ay), gfac, res)
        if brake > 1.0:
            assert worst(0.0, -brake * (1 - 1e-6)) <= 0.0
            if brake < pm.brake_force * (1 - 1e-9):  # else the variable's bound limits it
                assert worst(0.0, -brake * (1 + 1e-4)) > 0.0
        if traction > 1.0:
            assert worst(traction * (1 - 1e-6), 0.0) <= 0.0 < worst(traction * (1 + 1e-4), 0.0)


@pytest.mark.parametrize(
    ("name", "overrides"), [(name, []) for name in CARS] + [("subaru-wrx-sti-2010", PER_AXLE)]
)
def test_point_mass_cornering_limit_is_the_kernels_speed_bound(name, overrides):
    # the kernel's speed bound is the highest speed at which the car can coast on a curvature
    # (no drive or brake force; drag, rolling and slip resistance decelerate it): there the
    # optimal control's axle that saturates first is at its lateral limit, and with the
    # rolling resistance in its tyres' ellipses a little slower is feasible, a little faster
    # is not
    from lapsim.vehicle.loads import lateral_force_split, wheel_loads

    pm = om.PointMass.from_vehicle(load_vehicle(name, overrides))
    p, t = pack_vehicle(load_vehicle(name, overrides))
    for radius in (15.0, 60.0, 250.0):
        v = float(limits.speed_bound_at(p, t, 1.0 / radius, -1.0))
        if v >= pm.speed_cap * (1 - 1e-9):
            continue
        gfac = speed_grip(p, t, v)

        def coasting(speed, gfac=gfac, radius=radius):
            ay = speed * speed / radius
            res = limits.cornering_resistance(p, t, speed, ay, gfac)
            lat = om.wheel_grip(p, wheel_loads(p, speed, -res / p.mass, ay), gfac)
            need_f, need_r = lateral_force_split(p, p.mass * ay)
            usage = max(need_f / (lat[0] + lat[1]), need_r / (lat[2] + lat[3]))
            worst = max(
                _numeric(lambda s, a: om.grip_constraints(pm, s, a, 0.0, 0.0, gfac, res), speed, ay)
            )
            return usage, worst

        assert coasting(v)[0] == pytest.approx(1.0, rel=1e-9)
        assert coasting(v * (1 - 1e-3))[1] < 0.0 < coasting(v * (1 + 1e-3))[1]


@pytest.mark.parametrize("name", CARS)
def test_drive_force_envelope_is_the_kernels_best_gear_force(name):
    pv = pack_vehicle(load_vehicle(name))
    p, t = pv
    speed, force = drive_force_envelope(p, t)
    assert speed[-1] == pytest.approx(p.speed_cap)
    for v, f in zip(speed[5:-1:7], force[5:-1:7], strict=True):
        expected = gear_force(p, t, v, driving.best_gear(p, t, v))
        assert f == pytest.approx(expected, rel=1e-9)


def _schedule(speed, gear, closed=True):
    """A schedule of one gear at the given speeds, no shift (1 m cells)."""
    return GridSchedule.constant(np.asarray(speed, dtype=float), 1.0, gear, closed)


@pytest.mark.parametrize("name", CARS)
def test_the_gearboxs_full_load_force_is_the_kernels_in_every_gear(name):
    # away from the rev limit, idle and the launch speed (where the spline and the smooth
    # clutch slip round the table's corners) the optimal control's force in a gear is
    # gear_force's; the speed bound is the rev limit's road speed in the gear
    pm = om.PointMass.from_vehicle(load_vehicle(name))
    p, tab, box = pm.params, pack_vehicle(load_vehicle(name)).table, pm.gearbox
    for gear, ratio in enumerate(pm.tables.ratios):
        v_rev = p.rev_limit * p.wheel_radius / ratio
        v_low = max(p.idle, p.launch if gear == 0 else p.idle) * p.wheel_radius / ratio
        speed = np.linspace(v_low * 1.05, v_rev * 0.97, 9)
        data = box.data(_schedule(speed, gear))
        expected = [gear_force(p, tab, v, gear) for v in speed]
        assert box.full_force_values(speed, data) == pytest.approx(expected, rel=2e-3)
        assert np.allclose(data["speed_cap"], v_rev, rtol=1e-12)


@pytest.mark.parametrize("overrides", [[], PER_AXLE])
def test_grip_factor_against_speed_follows_the_kernels(overrides):
    # the one preset with a pressure/speed surface, at one pressure and at two
    car = load_vehicle("subaru-wrx-sti-2010", overrides)
    pm = om.PointMass.from_vehicle(car)
    assert not pm.constant_grip
    pv = pack_vehicle(car)
    for v in (5.0, 22.25, 40.0, 61.5):
        expected = speed_grip(pv.params, pv.table, v)
        assert _numeric(pm.grip_factor, v) == pytest.approx(expected, rel=1e-4)
        assert expected[0] == pytest.approx(car.tire.grip_factor(v), rel=1e-3)
        assert expected[1] == pytest.approx(car.tire.grip_factor(v, rear=True), rel=1e-3)
    assert om.PointMass.from_vehicle(load_vehicle("formula")).grip_factor(30.0) == (1.0, 1.0)


def test_research_car_drive_force_is_tums_limit():
    pm = om.PointMass.from_vehicle(load_vehicle("tum-research-car"))
    v = np.linspace(2.0, 69.0, 68)
    expected = np.minimum(7000.0, 230e3 / v)
    force = pm.gearbox.full_force_values(v, pm.gearbox.data(_schedule(v, 0)))
    assert np.allclose(force, expected, rtol=2e-3)
    assert pm.speed_cap == pytest.approx(70.0)
    assert not pm.gearbox.lags and pm.gearbox.variables == ()


# --- the load-transfer model's pieces ----------------------------------------------------------


def test_wheel_loads_are_weight_downforce_and_load_transfer():
    car = load_vehicle("tum-research-car")
    p, _ = pack_vehicle(car)
    ch = car.chassis
    for v, ax, ay in [(20.0, -8.0, 5.0), (50.0, 3.0, -12.0), (65.0, 0.0, 0.0)]:
        fl, fr, rl, rr = _numeric(lambda *a: loads.wheel_loads(p, *a), v, ax, ay)
        lift = 0.5 * car.aero.air_density * car.aero.lift_area * v * v
        shift = car.mass * ax * ch.cg_height / ch.wheelbase
        front = car.mass * GRAVITY * ch.weight_dist_front + lift * car.aero.balance_front
        rear = car.mass * GRAVITY + lift - front
        assert fl + fr == pytest.approx(front - shift)
        assert rl + rr == pytest.approx(rear + shift)
        roll = car.mass * ay * ch.cg_height
        share = ch.lateral_transfer_front
        assert fr - fl == pytest.approx(2.0 * roll * share / ch.track_front)  # left turn: right
        assert rr - rl == pytest.approx(2.0 * roll * (1.0 - share) / ch.track_rear)


def test_magic_formula_peak_is_tums_load_dependent_friction():
    car = load_vehicle("tum-research-car")
    model = om.DoubleTrack.from_vehicle(car)
    mu_ref = car.tire.mu_lat
    p = model.pm.params
    for load in (1500.0, 3000.0, 6000.0):
        peak = _numeric(lambda f: tire_grip(mu_ref, f, p.load_ref, p.load_sens_lat), load)[0]
        assert peak == pytest.approx(1.0 * load * (1.0 - 0.1 * load / 3000.0), rel=1e-12)
        slips = np.linspace(0.0, 0.3, 3001)
        forces = [
            _numeric(lambda a, d=peak: magic_formula(a, d, 10.0, 2.5, 1.0, ops=ca), a)[0]
            for a in slips[::10]
        ]
        assert max(forces) == pytest.approx(peak, rel=1e-4)
    for ratio in (0.1, 0.5, 0.9):
        slip = magic_formula_slip(np.array([ratio]), 10.0, 2.5, 1.0)[0]
        assert _numeric(lambda a: magic_formula(a, 1.0, 10.0, 2.5, 1.0, ops=ca), slip)[0] == (
            pytest.approx(ratio, rel=1e-9)
        )


def test_the_vehicle_fields_of_the_load_transfer_model_are_validated():
    from lapsim.errors import ConfigError

    car = load_vehicle("tum-research-car", ["chassis.yaw_inertia=1.5e3 kg*m^2"])
    assert car.chassis.yaw_inertia == 1500.0 and car.chassis.steer_max == 0.35
    with pytest.raises(ConfigError, match=r"tire\.magic_formula\.E must be between -20 and 1"):
        load_vehicle("tum-research-car", ["tire.magic_formula.E=1.5"])
    with pytest.raises(ConfigError, match=r"chassis\.yaw_inertia must be > 0"):
        load_vehicle("tum-research-car", ["chassis.yaw_inertia=-3"])


def test_research_car_and_its_dump_load_without_pint(tmp_path):
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import sys
        from lapsim.io.vehicle_files import dump_vehicle_toml, load_vehicle
        car = load_vehicle("tum-research-car")
        path = {str(tmp_path / "car.toml")!r}
        open(path, "w").write(dump_vehicle_toml(car))
        print(load_vehicle(path) == car, "pint" in sys.modules)
        """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "False"]


def test_load_transfer_model_names_the_missing_vehicle_keys():
    with pytest.raises(LapsimError, match=r"chassis\.yaw_inertia and tire\.magic_formula"):
        optimize_line(_ring(), load_vehicle("formula"), "mintime", model="load_transfer")


# --- known optima ----------------------------------------------------------------------------


def test_on_a_ring_the_point_mass_line_hugs_the_inner_edge():
    ring = _ring()
    car = point_mass_car()  # no aero, constant friction, power to spare
    result = optimize_line(ring, car, "mintime")  # from the mincurv line, the outer edge
    assert result.success, result.message
    offset = lambda_to_offset(ring, result.lam)
    # the optimization's bounds sit LIMIT_BUFFER inside the car's limits (see _grid_limits)
    inner = lateral_limits(ring, car)[1] - LIMIT_BUFFER
    assert np.all(offset > inner - 0.01)
    radius = 50.0 - inner[0]
    expected = 2 * math.pi * math.sqrt(radius / (1.2 * GRAVITY))  # v = sqrt(mu g R)
    assert result.diagnostics.lap_time_ocp == pytest.approx(expected, rel=2e-3)
    assert result.lap_time == pytest.approx(expected, rel=2e-3)


def test_on_a_ring_the_load_transfer_line_hugs_the_inner_edge_as_the_point_mass_does():
    ring = _ring()
    car = load_vehicle("tum-research-car")
    point_mass = optimize_line(ring, car, "mintime", warm_start="centerline")
    result = optimize_line(ring, car, "mintime", warm_start="centerline", model="load_transfer")
    assert result.success, result.message
    offset = lambda_to_offset(ring, result.lam)
    assert np.all(offset > lateral_limits(ring, car)[1] - LIMIT_BUFFER - 0.02)
    assert result.diagnostics.model == "load_transfer"
    assert 0 < result.diagnostics.ipopt_iterations_point_mass < result.iterations
    assert len(result.history) == result.iterations + 2  # each stage records its start too
    # both models hold the speed at which the driven inner wheel can still supply drag, rolling
    # and slip resistance; the double track shares the lateral force between inner and outer
    # tyre by their slip and so spares the inner driven wheel a little (measured: 0.35 %
    # faster); the point mass's optimal control and the lap simulation agree
    ocp, ocp_point_mass = result.diagnostics.lap_time_ocp, point_mass.diagnostics.lap_time_ocp
    assert ocp == pytest.approx(ocp_point_mass, rel=0.01)
    assert ocp_point_mass == pytest.approx(point_mass.lap_time, rel=1e-3)


@pytest.fixture(scope="module")
def berlin():
    track = load_track("berlin_2018")
    car = load_vehicle("tum-research-car")  # no shift time, no throttle lag
    return track, car, optimize_line(track, car, "mintime")


def test_mintime_beats_mincurv_beats_centerline(berlin):
    # measured: 82.52 s, 84.90 s and 93.08 s (the same with every CPU/BLAS variant tried)
    track, car, result = berlin
    assert result.success, result.message
    mincurv = optimize_line(track, car, "mincurv")
    centerline = optimize_line(track, car, "centerline")
    assert result.lap_time < mincurv.lap_time - 1.0
    assert mincurv.lap_time < centerline.lap_time - 4.0
    assert result.diagnostics.lap_time_start == pytest.approx(mincurv.lap_time)


def test_point_mass_lap_time_agrees_with_the_lap_simulation(berlin):
    _, _, result = berlin
    ocp, sim = result.diagnostics.lap_time_ocp, result.lap_time
    assert result.diagnostics.ocp_gap == pytest.approx(ocp - sim, abs=1e-12)
    assert abs(sim / ocp - 1.0) < 0.01
    assert result.summary()["lap_time_s"] == sim and "lap_time_sim_s" not in result.summary()
    # one gear, no shift, no lag: the first schedule is the last
    assert result.diagnostics.rounds == 1 and result.diagnostics.schedule == "stable"
    assert result.diagnostics.model == "point_mass"
    assert result.solve_time_s == result.solve_time == result.summary()["solve_time_s"] > 0
    assert result.diagnostics.ipopt_iterations == result.iterations > 0
    # IPOPT's two successful ends; which one depends on the path its arithmetic takes
    assert result.diagnostics.ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert len(result.history) == result.iterations + 1  # the start and every iteration


def test_line_stays_inside_the_track_minus_the_half_width(berlin):
    track, car, result = berlin
    lam_left, lam_right = lambda_limits(track, car)
    assert np.all(result.lam >= lam_left - 1e-9) and np.all(result.lam <= lam_right + 1e-9)
    # the driven path between the gates too, measured along the normal of the nearest station
    # of the reference line resampled at 0.1 m (its error is then below a millimetre)
    dense = track.resampled(0.1)
    n_min, n_max = lateral_limits(dense, car)
    points = np.column_stack([result.path.x, result.path.y])
    centre = np.column_stack([dense.x, dense.y])
    nearest = cKDTree(centre).query(points)[1]
    offset = np.einsum("ij,ij->i", points - centre[nearest], dense.normal[nearest])
    assert np.all(offset <= n_max[nearest] + 0.02) and np.all(offset >= n_min[nearest] - 0.02)


def test_load_transfer_model_on_berlin_is_within_two_percent_of_tums():
    track, car = load_track("berlin_2018"), load_vehicle("tum-research-car")
    margin = 0.7  # TUM's width_opt = 3.4 m: the 2.0 m car plus 0.7 m each side
    point_mass = optimize_line(track, car, "mintime", margin=margin)
    result = optimize_line(track, car, "mintime", margin=margin, model="load_transfer")
    assert result.success, result.message
    assert result.diagnostics.step == pytest.approx(3.0, rel=0.01)
    lam_left, lam_right = lambda_limits(track, car, margin)
    assert np.all(result.lam >= lam_left - 1e-9) and np.all(result.lam <= lam_right + 1e-9)
    ocp = result.diagnostics.lap_time_ocp
    # slower than the point mass (the same grip, shared by four tyres with yaw balance), and
    # within 2 % of TUM's 85.8 s for its double-track model of this car (measured 86.95 s; see
    # benchmarks/bench_mintime.py): the rest is mostly the combined-slip law, a friction
    # ellipse per tyre here, a Kamm circle mu Fz in TUM's model
    assert point_mass.diagnostics.lap_time_ocp < ocp
    assert ocp == pytest.approx(85.8, rel=0.02)


# --- stopping early ----------------------------------------------------------------------------


def test_iteration_limit_returns_a_usable_line():
    track, car = load_track("modena_2019"), load_vehicle("tum-research-car")
    result = optimize_line(track, car, "mintime", warm_start="centerline", max_iter=3)
    assert not result.success
    assert result.status == "max_iterations"
    assert "iteration limit" in result.message and "returning" in result.message
    assert np.all((result.lam >= 0) & (result.lam <= 1))
    assert np.isfinite(result.lap_time)
    assert result.lap_time <= result.diagnostics.lap_time_start + 1e-9


@pytest.mark.usefixtures("sigint_raises_keyboard_interrupt")
@pytest.mark.parametrize("how", ["raise", "signal"])
def test_ctrl_c_ends_in_status_interrupted_with_the_best_line(how):
    track, car = load_track("modena_2019"), load_vehicle("tum-research-car")
    seen = []

    def progress(info):
        seen.append(info)
        if info["iteration"] == 4:
            if how == "raise":
                raise KeyboardInterrupt
            os.kill(os.getpid(), signal.SIGINT)

    result = optimize_line(track, car, "mintime", warm_start="centerline", progress=progress)
    assert result.status == "interrupted" and not result.success
    assert "interrupted" in result.message
    assert [info["iteration"] for info in seen] == list(range(5))
    assert {"lap_time", "infeasibility", "message"} <= set(seen[0])
    assert np.isfinite(result.lap_time)
    assert result.lap_time <= result.diagnostics.lap_time_start + 1e-9


# --- options -------------------------------------------------------------------------------


def test_bad_options_are_errors_that_name_them():
    ring = _ring()
    car = point_mass_car()
    with pytest.raises(LapsimError, match="model must be one of point_mass, load_transfer"):
        optimize_line(ring, car, "mintime", model="bicycle")
    with pytest.raises(LapsimError, match="warm_start"):
        optimize_line(ring, car, "mintime", warm_start="gates")
    with pytest.raises(LapsimError, match="step must be > 0"):
        optimize_line(ring, car, "mintime", step=-1.0)
    with pytest.raises(
        LapsimError, match="'iterations' is not an option of method 'mintime'; it takes model, step"
    ):
        optimize_line(ring, car, "mintime", iterations=3)


# --- open courses ------------------------------------------------------------------------------
def test_open_straight_from_one_metre_per_second_matches_the_hand_computed_run():
    # the point-mass test car (300 N m x 4 / 0.3 m = 4 kN in its one gear, 1000 kg, no drag) on
    # a 100 m straight: 4 m/s^2 from the OCP's 1 m/s, t = (sqrt(v0^2 + 2 a L) - v0) / a, with
    # the line straight down the middle; the lap simulation starts from rest. The trapezoidal
    # rule on dt/ds = 1/v errs most where v is small: 0.06 % at a 0.5 m step, 1 % at 2 m
    s = np.arange(0.0, 100.01, 0.5)
    straight = Track(
        name="straight",
        closed=False,
        step=0.5,
        x=s,
        y=np.zeros_like(s),
        width_left=np.full(s.size, 4.0),
        width_right=np.full(s.size, 4.0),
    )
    car = point_mass_car("transmission.shift_time=0s")
    result = optimize_line(straight, car, "mintime", step=0.5)
    assert result.success, result.message
    a, v0, length = 4000.0 / 1000.0, om.SPEED_MIN, 100.0
    expected = (math.sqrt(v0 * v0 + 2 * a * length) - v0) / a
    assert result.diagnostics.lap_time_ocp == pytest.approx(expected, rel=1e-3)
    assert result.lap_time == pytest.approx(math.sqrt(2 * length / a), rel=1e-3)
    assert result.diagnostics.step == pytest.approx(0.5)
    assert np.allclose(lambda_to_offset(straight, result.lam), 0.0, atol=1e-3)


def test_open_skidpad_figure_eight_beats_mincurv_and_agrees_with_the_lap_simulation():
    # the course crosses itself: each gate is cut on its own pass of the line
    track = load_track("skidpad")
    car = load_vehicle("fsae", ["transmission.shift_time=0 s", "engine.throttle_time_constant=0 s"])
    result = optimize_line(track, car, "mintime")
    assert result.success, result.message
    mincurv = optimize_line(track, car, "mincurv")
    assert result.lap_time < mincurv.lap_time
    # no shifts and no throttle lag: the two lap times differ by the launch to 1 m/s
    ocp, sim = result.diagnostics.lap_time_ocp, result.lap_time
    assert 0.0 < sim - ocp < 0.02 * sim
    lam_left, lam_right = lambda_limits(track, car)
    assert np.all(result.lam >= lam_left - 1e-9) and np.all(result.lam <= lam_right + 1e-9)
