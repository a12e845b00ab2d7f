"""Shortest-path and minimum-curvature lines (lapsim.optimize.shortest, .mincurv and the
curvature QP under mincurv, .curvature_qp): known optima on a ring, real circuits against the
centerline and TUM's published race line, statuses, options and solver settings."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from scipy import sparse
from scipy.sparse.linalg import spsolve
from scipy.spatial import cKDTree

from lapsim.errors import LapsimError
from lapsim.io.track_catalog import data_path, load_track
from lapsim.io.track_files import track_from_centerline
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize import mincurv as mincurv_module
from lapsim.optimize.api import optimize_line
from lapsim.optimize.common import DEFAULT_MARGIN, lambda_limits, lambda_to_offset, lateral_limits
from lapsim.optimize.curvature_qp import (
    KAPPA_SCALE,
    ClarabelSettings,
    curvature_model,
    knot_weights,
    solve_bounded_qp,
    spline_state,
)
from lapsim.optimize.mincurv import mincurv
from lapsim.optimize.options import MincurvOptions
from lapsim.optimize.shortest import OsqpSettings, shortest
from lapsim.track import geometry
from lapsim.track.track import Track

DEFAULT_TOL = MincurvOptions().tol  # [1/m]
RING_RADIUS = 50.0  # [m]
RING_WIDTH = 12.0  # [m]


def ring(clockwise: bool = False) -> Track:
    """An annulus: closed circle of radius 50 m, 6 m to either side, a station per metre."""
    n = int(round(2 * np.pi * RING_RADIUS))
    theta = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    sign = -1.0 if clockwise else 1.0
    half = np.full(n, 0.5 * RING_WIDTH)
    return Track(
        name="ring",
        closed=True,
        step=1.0,
        x=RING_RADIUS * np.cos(theta),
        y=sign * RING_RADIUS * np.sin(theta),
        width_left=half,
        width_right=half,
    )


@pytest.fixture(scope="module")
def formula():
    return load_vehicle("formula")


# --- known optima on a ring ---------------------------------------------------------------------
@pytest.mark.parametrize("clockwise", [False, True], ids=["ccw", "cw"])
@pytest.mark.parametrize("method, edge", [("shortest", "inner"), ("mincurv", "outer")])
def test_ring_optimum_hugs_the_expected_edge(formula, clockwise, method, edge):
    track = ring(clockwise)
    n_min, n_max = lateral_limits(track, formula)
    # left is the inside when driving counter-clockwise
    inner, outer = (n_min, n_max) if clockwise else (n_max, n_min)
    result = optimize_line(track, formula, method)
    assert result.success, result.message
    offset = lambda_to_offset(track, result.lam)
    np.testing.assert_allclose(offset, inner if edge == "inner" else outer, atol=0.01)
    clearance = 0.5 * formula.chassis.width + DEFAULT_MARGIN
    radius = RING_RADIUS + (-1 if edge == "inner" else 1) * (0.5 * RING_WIDTH - clearance)
    np.testing.assert_allclose(np.hypot(result.path.x, result.path.y), radius, atol=0.01)


def test_mincurv_on_a_ring_takes_one_step(formula):
    result = mincurv(ring(), formula)
    assert result.iterations == 1
    assert len(result.history) == 1 and result.diagnostics.curvature_error[0] < DEFAULT_TOL
    # the outer edge has the smallest curvature there is on the ring
    expected = 1.0 / (RING_RADIUS + 0.5 * RING_WIDTH - 0.5 * formula.chassis.width - DEFAULT_MARGIN)
    assert result.diagnostics.curvature_rms == pytest.approx(expected, rel=1e-4)


# --- real circuits ------------------------------------------------------------------------------
CIRCUITS = {  # name: (car, step [m]; None: the default, 2 m for circuits, 0.5 m for FS courses)
    "Monza": ("formula", None),
    "Silverstone": ("formula", 3.0),
    "berlin_2018": ("formula", 3.0),
    "fsg": ("fsae", None),
    # the plain sum of kappa^2 over the gates made this line 1.15 s slower than the centerline
    "modena_2019": ("tum-research-car", None),
}


@functools.cache
def solved(name: str) -> dict:
    """Track, car and the centerline, mincurv and shortest results, computed once."""
    car_name, step = CIRCUITS[name]
    track, car = load_track(name, step=step), load_vehicle(car_name)
    out = {"track": track, "car": car}
    for method in ("centerline", "mincurv", "shortest"):
        out[method] = optimize_line(track, car, method)
    return out


@pytest.fixture(scope="module", params=list(CIRCUITS))
def circuit(request):
    return solved(request.param)


def test_mincurv_beats_the_centerline(circuit):
    res, base = circuit["mincurv"], circuit["centerline"]
    assert res.success, res.message
    assert res.lap_time < base.lap_time
    assert res.diagnostics.curvature_rms < np.sqrt(np.mean(base.path.curvature**2))
    assert len(res.history) == res.iterations == len(res.diagnostics.curvature_error)
    assert res.diagnostics.curvature_error[-1] < DEFAULT_TOL


def test_shortest_is_shorter_than_the_centerline(circuit):
    res = circuit["shortest"]
    assert res.success, res.message
    assert res.message.startswith("OSQP: solved")
    assert res.path.length < circuit["centerline"].path.length
    assert res.path.length < circuit["mincurv"].path.length


@pytest.mark.parametrize("method", ["mincurv", "shortest"])
def test_line_keeps_the_car_inside_the_track(circuit, method):
    track, car, res = circuit["track"], circuit["car"], circuit[method]
    lo, hi = lambda_limits(track, car)
    assert np.all(res.lam >= lo - 1e-9) and np.all(res.lam <= hi + 1e-9)
    # Distance of the resampled line to the edges. The clearance holds along the gates; the
    # gates are not perpendicular to an edge where the width changes (noisy widths), and the
    # spline bulges a little between gates: measured at most 0.11 m closer (shortest on
    # berlin_2018). The car itself must stay on the track with room to spare.
    half = 0.5 * car.chassis.width
    for edge in (track.gate_left, track.gate_right):
        dense = geometry.resample_points(edge, track.closed, 0.05).points
        distance, _ = cKDTree(dense).query(res.path.points)
        assert distance.min() > half + DEFAULT_MARGIN - 0.15


def test_mincurv_is_near_tums_race_line():
    """Mean distance to TUM's minimum-curvature race line for Monza (same frame).

    Measured with the formula car: mean 0.64 m, median 0.49 m, 95th percentile 1.45 m. TUM's
    line comes within about 0.45 m of the edges (this one 1.25 m), and their linearization
    freezes the heading, which biases the line towards shorter ones (see
    ``docs/methods/mincurv.md``), so some stretches differ by a few metres. Tolerances: about
    1.5x measured.
    """
    tum = np.loadtxt(data_path("racetrack-database/racelines/Monza.csv"), delimiter=",")
    line = geometry.resample_points(solved("Monza")["mincurv"].path.points, True, 0.1).points
    distance, _ = cKDTree(line).query(tum)
    assert np.mean(distance) < 1.0
    assert np.median(distance) < 0.75


def test_coarser_optimization_step_stays_close(formula):
    monza = solved("Monza")
    track = monza["track"]
    res = mincurv(track, formula, step=10.0)
    assert res.diagnostics.optimized_gates == pytest.approx(len(track) / 5, abs=2)
    lo, hi = lambda_limits(track, formula)
    assert np.all(res.lam >= lo - 1e-9) and np.all(res.lam <= hi + 1e-9)
    # measured 83.74 s against 84.00 s on every gate
    assert res.lap_time == pytest.approx(monza["mincurv"].lap_time, abs=0.5)


# --- an open course -----------------------------------------------------------------------------
def test_open_s_curve(formula):
    s = np.arange(0.0, 400.0, 2.0)
    track = track_from_centerline(
        s,
        20.0 * np.sin(s / 40.0),
        np.full(s.size, 5.0),
        np.full(s.size, 5.0),
        closed=False,
        step=2.0,
        name="s-curve",
    )
    base = optimize_line(track, formula, "centerline")
    lo, hi = lambda_limits(track, formula)
    for method in ("shortest", "mincurv"):
        res = optimize_line(track, formula, method)
        assert res.success, res.message
        assert np.all(res.lam >= lo - 1e-9) and np.all(res.lam <= hi + 1e-9)
    assert res.lap_time < base.lap_time
    assert np.mean(res.path.curvature**2) < np.mean(base.path.curvature**2)


# --- the linearization and the QP solver --------------------------------------------------------
@pytest.mark.parametrize("closed", [True, False])
def test_curvature_model_is_exact_to_first_order(closed):
    track = load_track("Monza", step=6.0)
    gate = track.gate_right - track.gate_left
    gate_dir = gate / np.hypot(gate[:, 0], gate[:, 1])[:, None]
    points = track.gate_left + 0.4 * gate
    model = curvature_model(points, gate_dir, closed)
    n = len(points)
    kappa0 = geometry.curvature_from_derivatives(*_knot_derivatives(points, closed))
    np.testing.assert_allclose(KAPPA_SCALE * (model.L @ model.z0 - model.ell), kappa0, atol=1e-12)
    weight = _knot_weights(points, closed)
    np.testing.assert_allclose(
        model.R @ model.z0 - model.rho,
        np.sqrt(weight / model.w_ref) * kappa0 / KAPPA_SCALE,
        atol=1e-9,
    )
    rng = np.random.default_rng(1)
    move = 0.05 * np.sin(np.arange(n) / 5.0) + 0.01 * rng.standard_normal(n)
    errors, residual_errors = [], []
    for scale in (1.0, 0.5):
        u = scale * move
        z = np.concatenate([u, spsolve(model.E[:, n:].tocsc(), model.r - model.E[:, :n] @ u)])
        linear = KAPPA_SCALE * (model.L @ z - model.ell)
        moved = points + u[:, None] * gate_dir
        actual = geometry.curvature_from_derivatives(*_knot_derivatives(moved, closed))
        errors.append(np.max(np.abs(linear - actual)))
        residual = np.sqrt(_knot_weights(moved, closed) / model.w_ref) * actual / KAPPA_SCALE
        residual_errors.append(np.max(np.abs(model.R @ z - model.rho - residual)))
    # the errors are second order
    assert errors[1] / errors[0] == pytest.approx(0.25, abs=0.03)
    assert residual_errors[1] / residual_errors[0] == pytest.approx(0.25, abs=0.03)


def _knot_weights(points, closed):
    """Half the distance to each neighbouring point (one neighbour at the ends of an open
    line), by hand. [m]"""
    ahead = np.hypot(*(np.roll(points, -1, axis=0) - points).T)
    behind = np.roll(ahead, 1)
    if not closed:
        ahead[-1], behind[0] = 0.0, 0.0
    return 0.5 * (ahead + behind)


def test_objective_is_the_integral_of_the_squared_curvature_over_the_line():
    """``sum w kappa^2`` does not depend on how the points are spaced along the line, unlike
    the plain sum over the gates: an ellipse (semi-axes 30 m and 15 m) with its points
    crowded towards the tight ends or towards the flat sides. [1/m]"""

    def state(crowding):
        t = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
        t = t + crowding * np.sin(2.0 * t)
        return spline_state(np.column_stack([30.0 * np.cos(t), 15.0 * np.sin(t)]), True)

    t = np.linspace(0.0, 2.0 * np.pi, 100_000, endpoint=False)  # exact: kappa = ab / r^3
    r = np.hypot(30.0 * np.sin(t), 15.0 * np.cos(t))
    exact = np.sum((30.0 * 15.0 / r**3) ** 2 * r) * (t[1] - t[0])
    ends, sides = state(-0.4), state(0.4)  # spacing 0.05 to 0.85 m, 0.09 to 0.55 m
    for s in (ends, sides):
        assert s.objective == pytest.approx(exact, rel=1e-3)  # measured 1.4e-4 and 5.5e-4
        np.testing.assert_allclose(knot_weights(s.h, True), s.weight)
        assert s.weight.sum() == pytest.approx(s.h.sum())
    # the plain sum (times the mean spacing) counts the crowded part more: measured 2.6 and
    # 0.81 times the integral
    plain = [np.sum(s.curvature**2) * np.mean(s.h) for s in (ends, sides)]
    assert plain[0] > 2.0 * exact and plain[1] < 0.9 * exact


def _knot_derivatives(points, closed):
    spline = geometry.fit_spline(points, closed)
    t = spline.x[: len(points)]
    return spline(t, 1), spline(t, 2)


# min (z0 - 3)^2 + (z1 - 3)^2  s.t.  z0 - z1 = 0,  -1 <= z0 <= 1  ->  z = (1, 1)
SMALL_QP = (
    sparse.diags([2.0, 2.0]),
    np.array([-6.0, -6.0]),
    sparse.csr_matrix([[1.0, -1.0]]),
    np.zeros(1),
    np.array([-1.0]),
    np.array([1.0]),
)


def test_bounded_qp_solve_meets_the_kkt_conditions():
    P, q, E, r, lo, hi = SMALL_QP
    sol = solve_bounded_qp(P, q, E, r, lo, hi)
    assert sol.solved and sol.status == "Solved", sol.status
    np.testing.assert_allclose(sol.z, [1.0, 1.0], atol=1e-7)
    assert sol.y_hi[0] == pytest.approx(8.0, rel=1e-6)  # d objective / d bound = 2 * 2 * 2
    assert sol.y_lo[0] == pytest.approx(0.0, abs=1e-6)  # inactive bound
    # stationarity with the equality's multiplier: P z + q + E' y_eq + (y_hi - y_lo) e_0 = 0
    grad = P @ sol.z + q
    grad[0] += sol.y_hi[0] - sol.y_lo[0]
    y_eq = -grad[1] / E[0, 1]
    np.testing.assert_allclose(grad + E.T.toarray()[:, 0] * y_eq, 0.0, atol=1e-6)
    assert sol.y_hi[0] * (hi[0] - sol.z[0]) == pytest.approx(0.0, abs=1e-6)  # complementarity


def test_bounded_qp_failures_have_no_solution_and_name_the_status():
    P, q, E, r, lo, hi = SMALL_QP
    infeasible = solve_bounded_qp(
        P, q, sparse.csr_matrix([[1.0, 0.0]]), np.array([5.0]), lo, hi
    )  # z0 = 5 outside [-1, 1]
    assert not infeasible.solved and infeasible.z is None
    assert infeasible.status == "PrimalInfeasible"
    stopped = solve_bounded_qp(P, q, E, r, lo, hi, settings=ClarabelSettings(max_iter=1))
    assert not stopped.solved and stopped.status == "MaxIterations"


# --- statuses, progress and options --------------------------------------------------------------
@pytest.fixture(scope="module")
def small_track():
    return load_track("berlin_2018", step=6.0)


def test_line_is_the_same_from_another_start_and_in_the_mirror(small_track, formula):
    base = mincurv(small_track, formula)
    mirrored = mincurv(small_track.mirrored(), formula)
    np.testing.assert_allclose(1.0 - mirrored.lam, base.lam, atol=1e-8)
    k = 37  # stations
    shifted = mincurv(small_track.shifted_start(k * small_track.length / len(small_track)), formula)
    np.testing.assert_allclose(shifted.lam, np.roll(base.lam, -k), atol=1e-8)
    # The same line, resampled at 6 m from another start: the simulated lap time depends on
    # where the samples fall in the corners, by up to 0.054 s (measured over starts 1 m apart;
    # 0.014 s at a 3 m step, nothing at 1 m).
    assert shifted.lap_time == pytest.approx(base.lap_time, abs=0.1)


def test_progress_is_called_once_per_iteration(small_track, formula):
    calls = []
    res = mincurv(small_track, formula, progress=calls.append, iterations=3, tol=1e-12)
    assert res.status == "max_iterations" and not res.success
    assert [c["iteration"] for c in calls] == [1, 2, 3]
    assert [c["lap_time"] for c in calls] == pytest.approx(list(res.history))
    assert {"curvature_error", "step_length", "newton_iterations", "message"} <= set(calls[0])


def test_interrupt_returns_the_best_line_so_far(small_track, formula):
    def stop_at_second(info):
        if info["iteration"] == 2:
            raise KeyboardInterrupt

    res = mincurv(small_track, formula, progress=stop_at_second)
    assert res.status == "interrupted" and not res.success
    assert res.iterations == 2
    assert res.lap_time == pytest.approx(min(res.history), abs=1e-9)


def test_solver_failure_returns_the_best_line_so_far(small_track, formula, monkeypatch):
    real = mincurv_module.solve_curvature_qp
    calls = []

    def fail_second(model, u_lo, u_hi, settings):  # Clarabel stopped after one iteration
        calls.append(1)  # in the 2nd QP
        if len(calls) == 2:
            settings = dataclasses.replace(settings, max_iter=1)
        return real(model, u_lo, u_hi, settings)

    monkeypatch.setattr(mincurv_module, "solve_curvature_qp", fail_second)
    res = mincurv(small_track, formula, tol=1e-12)
    assert res.status == "solver_failed" and not res.success
    assert "Clarabel" in res.message and "MaxIterations" in res.message
    assert "re-linearization 2" in res.message
    assert res.iterations == 1 and res.lap_time == pytest.approx(res.history[0], abs=1e-9)


def test_solver_failure_before_any_line_returns_the_reference_line(small_track, formula):
    res = mincurv(small_track, formula, solver=ClarabelSettings(max_iter=1))
    lo, hi = lambda_limits(small_track, formula)
    reference = np.clip(small_track.width_left / small_track.width, lo, hi)  # offset 0
    assert res.status == "solver_failed" and res.iterations == 0
    assert "MaxIterations" in res.message and "re-linearization 1" in res.message
    np.testing.assert_allclose(res.lam, reference)


def test_shortest_reports_osqp_failure(small_track, formula):
    res = shortest(small_track, formula, solver=OsqpSettings(max_iter=1))
    assert res.status == "solver_failed" and not res.success
    assert "maximum iterations reached" in res.message


@pytest.mark.parametrize(
    "method, settings",
    [("mincurv", ClarabelSettings(max_iter=1)), ("shortest", OsqpSettings(max_iter=1))],
)
def test_solver_settings_reach_the_solver_through_optimize_line(
    small_track, formula, method, settings
):
    assert optimize_line(small_track, formula, method, solver=settings).status == "solver_failed"


@pytest.mark.parametrize(
    "method, settings", [("mincurv", {"max_iter": 1}), ("shortest", ClarabelSettings())]
)
def test_solver_settings_of_the_wrong_type_are_errors(small_track, formula, method, settings):
    with pytest.raises(LapsimError, match="solver"):
        optimize_line(small_track, formula, method, solver=settings)


def test_solver_settings_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        ClarabelSettings().max_iter = 1


@pytest.mark.parametrize(
    "options, word",
    [
        ({"iterations": 0}, "iterations"),
        ({"iterations": 2.5}, "iterations"),
        ({"tol": -1.0}, "tol"),
        ({"tol": "small"}, "tol"),
        ({"step": 0.0}, "step"),
        ({"step": "coarse"}, "step"),
        ({"smoothing": 1.0}, "smoothing"),
    ],
)
def test_bad_options_are_errors_that_name_them(small_track, formula, options, word):
    with pytest.raises(LapsimError, match=word):
        optimize_line(small_track, formula, "mincurv", **options)


@pytest.mark.parametrize(("n", "half"), [(50, 3), (997, 7), (20, 15)])
@pytest.mark.parametrize(("mode", "ndimage_mode"), [("wrap", "wrap"), ("edge", "nearest")])
def test_smooth_cover_is_scipys_dilation_then_two_running_means(n, half, mode, ndimage_mode):
    """The NumPy ``_smooth_cover`` (no SciPy import on the mincurv path) against SciPy's filters,
    including a reach longer than the array (the wrap then goes round more than once)."""
    from scipy.ndimage import maximum_filter1d, uniform_filter1d

    v = np.maximum(np.random.default_rng(n).normal(size=n), 0.0)
    expected = maximum_filter1d(v, 4 * half + 1, mode=ndimage_mode)
    for _ in range(2):
        expected = uniform_filter1d(expected, 2 * half + 1, mode=ndimage_mode)
    got = mincurv_module._smooth_cover(v, half, mode)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-13)
    assert np.all(got >= v - 1e-13)
