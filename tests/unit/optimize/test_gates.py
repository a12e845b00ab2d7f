"""The ``gates`` racing-line method: its spline, its lap-time gradient and the optimizer."""

from __future__ import annotations

import _thread
import json
import math
import threading
import time

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq
from scipy.spatial import cKDTree

from lapsim.errors import LapsimError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line
from lapsim.optimize.centerline import centerline
from lapsim.optimize.common import DEFAULT_MARGIN, lambda_limits, offset_to_lambda
from lapsim.optimize.diagnostics import StopReason
from lapsim.optimize.gates import crossings, design_gates, optimize_gates, start_lines
from lapsim.optimize.gates import descent as gates_descent
from lapsim.optimize.gates import options as gates_options
from lapsim.optimize.gates import problem as gates_problem
from lapsim.optimize.gates import spline as gg
from lapsim.optimize.options import GatesOptions
from lapsim.optimize.result import SUCCESSFUL, LineStatus
from lapsim.simulate.lap import packed
from lapsim.track import geometry
from lapsim.track.track import Track
from tests.conftest import GRAVITY, point_mass_car


@pytest.fixture(scope="module")
def fsg():
    return load_track("fsg")


@pytest.fixture(scope="module")
def fsae():
    return load_vehicle("fsae")


def _spline(track, gate_step):
    gates = design_gates(track, gate_step)
    lam = offset_to_lambda(track, np.zeros(len(track)))[gates]
    return gg.build_spline(track, gates, lam), lam


def _one_sided_differences(spline, pv, lam, h):
    """Forward and backward differences of the lap time in every design lambda."""
    base = gg.lap_time(spline, pv, lam)
    eye = np.eye(spline.size)
    up = np.array([gg.lap_time(spline, pv, lam + h * e) for e in eye])
    down = np.array([gg.lap_time(spline, pv, lam - h * e) for e in eye])
    return (up - base) / h, (base - down) / h


def _assert_adjoint_matches_differences(spline, pv, lam, h=1e-7):
    """The adjoint gradient against finite differences (h = 1e-7): a replay of the kernel's own
    step, the same direction (cosine > 0.999) and length (within 2 %) as the differences.

    The lap time is piecewise smooth: a gear decision or the axle that limits a corner can
    switch near the line, and where the line is straight the inner wheel changes side with the
    sign of the curvature (with an open differential the traction falls with |kappa|: a kink).
    A difference that straddles such a point measures the jump or the kink, not the gradient:
    on fsg's and the skidpad's centre lines some lie within 1e-5 of the line, none within 1e-7.
    Only components whose forward and backward differences agree (to 5 %) are compared, and
    they must be at least 90 % of all.
    """
    _, grad, info = gg.lap_time_gradient(spline, pv, lam)
    assert info.replay_error < 1e-9
    fwd, bwd = _one_sided_differences(spline, pv, lam, h)
    smooth = np.abs(fwd - bwd) <= 0.05 * np.maximum(np.abs(fwd), np.abs(bwd)) + 1e-6
    assert smooth.mean() >= 0.9, f"only {smooth.sum()} of {smooth.size} components are smooth"
    g, fd = grad[smooth], 0.5 * (fwd + bwd)[smooth]
    assert g @ fd / (np.linalg.norm(g) * np.linalg.norm(fd)) > 0.999
    assert np.linalg.norm(g) / np.linalg.norm(fd) == pytest.approx(1.0, abs=0.02)


# --- the spline ---------------------------------------------------------------------------------
def test_spline_is_the_periodic_cubic_spline_through_the_gate_points(fsg):
    spline, lam = _spline(fsg, 4.0)
    pts = spline.points(lam)
    exact = CubicSpline(spline.knots, np.vstack([pts, pts[:1]]), bc_type="periodic")
    geom = gg.line_geometry(spline, lam)
    # recover the sample parameters from the weights: a sample at a knot has weight 1 there
    t = np.linspace(spline.knots[0], spline.knots[-1], 2000, endpoint=False)
    k = np.searchsorted(spline.knots, t, side="right") - 1
    frac = (t - spline.knots[k]) / np.diff(spline.knots)[k]
    pos, d1, d2 = gg.sample_weights(spline.knots, spline.influence, k, frac)
    assert np.max(np.abs(pos @ pts - exact(t))) < 1e-7
    assert np.max(np.abs(d1 @ pts - exact(t, 1))) < 1e-7
    assert np.max(np.abs(d2 @ pts - exact(t, 2))) < 1e-7
    assert geom.points[0] == pytest.approx(pts[0], abs=1e-12)
    assert len(geom.curvature) == pytest.approx(len(fsg), rel=0.02)  # ~ one sample per station


def test_windowed_influence_matches_the_dense_solve():
    rng = np.random.default_rng(3)
    h = rng.uniform(4.0, 12.0, size=300)
    for closed, hh in ((True, h), (False, h[:-1])):
        a, c = gg._spline_rows(hh, closed, 300)
        dense = gg._dense_influence(a, c, closed)
        windowed = gg.spline_influence(hh, closed).toarray()
        assert np.max(np.abs(windowed - dense)) < 1e-9 * np.max(np.abs(dense))


def test_station_lambda_puts_every_station_on_its_gate_and_on_the_line(fsg):
    spline, lam = _spline(fsg, 4.0)
    lam = lam + 0.1 * np.sin(np.arange(spline.size) / 5.0)
    full = crossings.station_lambda(fsg, spline, lam)
    assert full[spline.gates] == pytest.approx(lam, abs=1e-12)
    t = np.linspace(spline.knots[0], spline.knots[-1], 20000, endpoint=False)
    k = np.searchsorted(spline.knots, t, side="right") - 1
    frac = (t - spline.knots[k]) / np.diff(spline.knots)[k]
    dense = gg.sample_weights(spline.knots, spline.influence, k, frac)[0] @ spline.points(lam)
    # the station points lie on the line: distance to the dense polyline (chords of ~1.5 cm,
    # whose sag is below 1e-5 m) near the nearest sample
    pts = fsg.gate_point(full)
    _, j = cKDTree(dense).query(pts)
    dist = np.full(len(pts), np.inf)
    for jj in (j - 1, j):
        a, b = dense[jj % len(dense)], dense[(jj + 1) % len(dense)]
        u = np.clip(np.sum((pts - a) * (b - a), axis=1) / np.sum((b - a) ** 2, axis=1), 0, 1)
        dist = np.minimum(dist, np.hypot(*(a + u[:, None] * (b - a) - pts).T))
    assert np.max(dist) < 2e-5
    c, a, _ = crossings.station_map(fsg, spline, lam)
    inner = np.setdiff1d(np.arange(len(fsg)), spline.gates)
    assert (c + a @ lam)[inner] == pytest.approx(full[inner], abs=1e-7)  # Newton tolerance


# --- the gradient -------------------------------------------------------------------------------
def test_geometry_adjoint_is_exact(fsg):
    spline, lam = _spline(fsg, 4.0)
    geom = gg.line_geometry(spline, lam)
    rng = np.random.default_rng(1)
    wk, ws = rng.normal(size=len(geom.curvature)), rng.normal(size=len(geom.curvature))

    def functional(x):
        g = gg.line_geometry(spline, x)
        return wk @ g.curvature + ws @ g.segment_length

    grad = gg.geometry_adjoint(spline, geom, wk, ws)
    h = 1e-6
    fd = np.array(
        [(functional(lam + h * e) - functional(lam - h * e)) / (2 * h) for e in np.eye(spline.size)]
    )
    assert np.linalg.norm(grad - fd) < 1e-6 * np.linalg.norm(fd)


def test_replay_reproduces_the_kernel_speeds(fsg, fsae):
    # the adjoint linearizes a replay of the kernel's forward step: it must be the same step
    spline, lam = _spline(fsg, 4.0)
    _, _, info = gg.lap_time_gradient(spline, packed(fsae), lam)
    assert info.status == 0
    assert info.replay_error < 1e-9


def test_gradient_matches_brute_force_finite_differences(fsg, fsae):
    # Measured (gate_step 4 m, 77 gates, centre line): cosine 0.99995, |g| / |fd| = 1.002 for
    # central differences with h = 1e-5, the same with every variant tried; with h = 1e-3 the
    # differences jump over gear switches and are meaningless (cosine 0.4), so the check uses a
    # small h.
    spline, lam = _spline(fsg, 4.0)
    pv = packed(fsae)
    lap, _, _ = gg.lap_time_gradient(spline, pv, lam)
    assert lap == pytest.approx(gg.lap_time(spline, pv, lam), abs=1e-12)
    _assert_adjoint_matches_differences(spline, pv, lam)


def test_gradient_on_an_open_course(fsae):
    # natural spline ends, standing start: measured cosine 0.99992, |g| / |fd| = 1.004 (every
    # variant tried)
    track = load_track("skidpad")
    assert not track.closed
    spline, lam = _spline(track, 2.0)
    _assert_adjoint_matches_differences(spline, packed(fsae), lam)


@pytest.mark.slow
def test_gradient_matches_brute_force_on_a_circuit():
    # Monza, formula car, 579 gates: measured cosine 0.99987, |g| / |fd| = 1.011 (h = 1e-5)
    track, car = load_track("Monza"), load_vehicle("formula")
    spline, lam = _spline(track, 10.0)
    _assert_adjoint_matches_differences(spline, packed(car), lam)


def test_the_compiled_hot_path_releases_the_gil():
    # the starts run in threads: every numba function of the lap simulation and of its adjoint
    # must be compiled nogil (and stay cached)
    from numba.core.registry import CPUDispatcher

    from lapsim.simulate import adjoint, braking, driving, kernel
    from lapsim.vehicle import envelope, limits

    # the lap simulation (the physics of lapsim.vehicle is compiled into these), the exact
    # limits and their envelope; the adjoint and the spline of the gates
    for modules, least in (
        ((kernel, braking, driving), 15),
        ((limits, envelope), 12),
        ((adjoint, gg), 6),
    ):
        jitted = [
            f
            for module in modules
            for f in vars(module).values()
            if isinstance(f, CPUDispatcher) and f.py_func.__module__ == module.__name__
        ]
        assert len(jitted) >= least
        for f in jitted:
            assert f.targetoptions.get("nogil") is True, f.__name__
            assert type(f._cache).__name__ == "FunctionCache", f.__name__


# --- the optimizer ------------------------------------------------------------------------------
# The lap time is only piecewise smooth (the gear choice and the shifts switch discretely), so
# where a descent stops, after how many iterations and whether its status is "converged" or
# "stalled", depends on the last bits of its arithmetic: on the CPU and on the kernels OpenBLAS
# and NumPy pick for it. The tests below assert what any correct run must give. Figures measured
# at commit b2d8ac6 on an Intel Xeon (Emerald Rapids, 2 cores, KVM), numpy 2.4.6, scipy 1.17.1,
# numba 0.68.1, with OpenBLAS's default kernel there (SkylakeX), forced to Haswell, SandyBridge
# or Prescott (OPENBLAS_CORETYPE), and with NumPy's own loops held to SSE4.2
# (NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR"); NUMBA_CPU_NAME=generic and
# OPENBLAS_NUM_THREADS=1 changed nothing.
def _within_limits(track, car, lam, tol=1e-9):
    lo, hi = lambda_limits(track, car)
    return bool(np.all(lam >= lo - tol) and np.all(lam <= hi + tol))


def _clear_of_the_edges(track, car, path, slack=0.15):
    """The driven path keeps the car on the track: every point at least the car's half width
    plus the margin from both edges, less ``slack`` (the gates are not perpendicular to an edge
    where the width changes, and the line bulges a little between gates). [m]"""
    half = 0.5 * car.chassis.width
    for edge in (track.gate_left, track.gate_right):
        dense = geometry.resample_points(edge, track.closed, 0.05).points
        distance, _ = cKDTree(dense).query(path.points)
        if distance.min() <= half + DEFAULT_MARGIN - slack:
            return False
    return True


#: Starts "centre,outside" on fsg (23.54 s on the centerline), measured (see above): the best
#: 19.57 s (SandyBridge kernel: both "converged", outside at 21.85 s), 19.78 s (Haswell: centre
#: "converged" after 140 iterations, outside "stalled" at 20.67 s), 19.83 s (NumPy at SSE4.2:
#: both "stalled", outside at 21.61 s), 19.95 s (Prescott: both "stalled", outside at 21.23 s)
#: or 20.09 s (SkylakeX: centre "stalled" after 99 iterations, outside "converged" at
#: 21.12 s). Each start gains 15 % to 20 % of its start line's lap time (23.62 s and 25.75 s).
FSG_GAIN_OVER_CENTERLINE = 2.0  # [s]
FSG_GAIN_OVER_START = 0.10  # [-] of the start line's lap time


def test_gates_beats_the_centerline_and_its_starts_on_fsg(fsg, fsae):
    base = centerline(fsg, fsae)
    res = optimize_gates(fsg, fsae, starts="centre,outside")
    assert res.method == "gates"
    assert res.status in SUCCESSFUL and res.success, res.message
    assert res.lap_time < base.lap_time - FSG_GAIN_OVER_CENTERLINE
    minima = res.diagnostics.local_minima
    assert sorted(m.start for m in minima) == ["centre", "outside"]
    assert [m.lap_time for m in minima] == sorted(m.lap_time for m in minima)
    assert minima[0].distinct and minima[0].lap_time == pytest.approx(res.lap_time)
    for m in minima:
        assert m.stop.status in SUCCESSFUL, m.stop.message
        assert m.lap_time < (1.0 - FSG_GAIN_OVER_START) * m.start_lap_time, m.start
    assert np.all(np.diff(res.history) <= 0.0)
    assert res.history[-1] < res.history[0]
    assert _within_limits(fsg, fsae, res.lam)
    assert _clear_of_the_edges(fsg, fsae, res.path)
    assert res.lap.lap_time == pytest.approx(res.lap_time)
    summary = json.loads(json.dumps(res.summary()))  # the CLI writes it to summary.json
    assert summary["status"] == res.status and summary["start"] == res.diagnostics.start
    assert [m["lap_time_s"] for m in summary["local_minima"]] == [m.lap_time for m in minima]


def test_an_interrupt_returns_the_best_line_so_far(fsg, fsae):
    seen = []

    def progress(info):
        seen.append(info)
        if info["iteration"] == 3:
            raise KeyboardInterrupt

    res = optimize_gates(fsg, fsae, starts="centre", progress=progress)
    assert res.status == LineStatus.INTERRUPTED and not res.success
    assert {"iteration", "lap_time", "start", "message"} <= set(seen[0])
    assert len(res.history) == 4  # the start and three iterations
    assert _within_limits(fsg, fsae, res.lam)
    assert res.lap_time < centerline(fsg, fsae).lap_time


def _both_started(seen) -> bool:
    """Whether both starts have reported an iteration: a trigger that waits for it does not
    depend on how the operating system schedules the two threads."""
    return {info["start"] for info in seen} == {"centre", "outside"}


def test_an_interrupting_callback_stops_every_parallel_start(fsg, fsae):
    # the callback runs in the worker threads, one call at a time; KeyboardInterrupt raised in
    # it by one start stops the other at its next lap simulation
    seen, active, overlaps, raised_at = [], [0], [], []

    def progress(info):
        active[0] += 1
        overlaps.append(active[0])
        time.sleep(1e-4)  # give another thread the chance to enter if it could
        seen.append(info)
        active[0] -= 1
        if info["start"] == "outside" and info["iteration"] >= 3 and _both_started(seen):
            raised_at.append(info["iteration"])
            raise KeyboardInterrupt

    res = optimize_gates(fsg, fsae, starts="centre,outside", workers=2, progress=progress)
    assert res.status == LineStatus.INTERRUPTED and not res.success
    assert max(overlaps) == 1
    assert all(
        info["starts_total"] == 2 and info["best_lap_time"] <= info["lap_time"] for info in seen
    )
    minima = {m.start: m for m in res.diagnostics.local_minima}
    assert minima["outside"].iterations == raised_at[0]
    assert minima["centre"].stop.status == minima["outside"].stop.status == LineStatus.INTERRUPTED
    assert minima["centre"].stop.reason == StopReason.INTERRUPTED
    # stopped within about one lap simulation: measured 3 to 4 iterations with every variant
    # tried; uninterrupted, this start runs 82 to 140 iterations (see the fsg test above)
    assert minima["centre"].iterations < 50
    assert _within_limits(fsg, fsae, res.lam)
    assert res.lap_time < centerline(fsg, fsae).lap_time


@pytest.mark.usefixtures("sigint_raises_keyboard_interrupt")
def test_ctrl_c_in_the_calling_thread_stops_every_worker(fsg, fsae):
    # Ctrl-C reaches the main thread only: it sets the stop flag, every start returns its best
    # iterate so far, the result is the best of them
    fired = threading.Event()
    seen = []

    def progress(info):
        seen.append(info)
        if info["iteration"] >= 3 and _both_started(seen) and not fired.is_set():
            fired.set()
            _thread.interrupt_main()  # as if Ctrl-C were pressed now

    res = optimize_gates(fsg, fsae, starts="centre,outside", workers=2, progress=progress)
    assert fired.is_set()
    assert res.status == LineStatus.INTERRUPTED and not res.success
    minima = res.diagnostics.local_minima
    assert len(minima) == 2 and all(m.stop.status == LineStatus.INTERRUPTED for m in minima)
    # measured: 3 to 7 iterations each with every variant tried, against 78 to 220 to end
    # uninterrupted
    assert all(m.iterations < 50 for m in minima)
    assert _within_limits(fsg, fsae, res.lam)
    assert np.all(np.diff(res.history) <= 0.0)


def test_an_error_in_one_start_stops_the_others_and_is_raised(fsg, fsae):
    seen = []

    def progress(info):
        seen.append(info)
        if info["start"] == "outside" and info["iteration"] >= 2 and _both_started(seen):
            raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        optimize_gates(fsg, fsae, starts="centre,outside", workers=2, progress=progress)
    # measured: 2 or 3 iterations; uninterrupted, 82 to 140
    assert max(info["iteration"] for info in seen if info["start"] == "centre") < 50


#: Three starts on fsg, design gates every 4 m, at most 50 iterations. How each ends depends on
#: the machine (measured, see above: mincurv "converged" after 15 iterations at 18.69 s every
#: time; outside "stalled" after 36 (SkylakeX) or 45 iterations (NumPy at SSE4.2) or at max_iter
#: (Haswell, Prescott, SandyBridge); centre at max_iter (SkylakeX, SandyBridge) or "stalled"
#: after 12 (Haswell), 27 (NumPy at SSE4.2) or 39 (Prescott)), so the tests check what holds
#: whichever way each ends.
THREE_WAYS = dict(starts="outside,mincurv,centre", gate_step=4.0, max_iter=50)
#: Statuses a start that was not interrupted can end with.
FINISHED = (*SUCCESSFUL, LineStatus.MAX_ITERATIONS)


@pytest.fixture(scope="module")
def three_ways(fsg, fsae):
    return optimize_gates(fsg, fsae, workers=1, **THREE_WAYS)


def test_the_result_does_not_depend_on_the_number_of_workers(fsg, fsae, three_ways):
    # promised on any machine: each start computes everything it uses (same machine, same run)
    def key(res):
        return [
            (m.start, m.lap_time, m.model_lap_time, m.iterations, m.stop, m.lam_fingerprint)
            for m in res.diagnostics.local_minima
        ]

    ref = three_ways
    assert ref.diagnostics.workers == 1
    assert len(ref.diagnostics.local_minima) == 3
    assert all(m.stop.status in FINISHED for m in ref.diagnostics.local_minima)
    res = optimize_gates(fsg, fsae, workers=3, **THREE_WAYS)  # more threads than cores here
    assert res.diagnostics.workers == 3
    assert key(res) == key(ref)
    assert np.array_equal(res.lam, ref.lam) and np.array_equal(res.history, ref.history)
    assert res.lap_time == ref.lap_time and res.message == ref.message
    assert res.diagnostics.lap_evaluations == ref.diagnostics.lap_evaluations


def test_every_start_ends_with_the_status_its_figures_call_for(three_ways):
    # whichever way a start ends: a stall is a step that the gradient says should gain more than
    # tol x lap time and that costs time, at a switch of the simulation; "converged" either
    # stopped gaining or has a gradient too small to gain more; max_iter is the limit
    tol = 1e-7  # the default of optimize_gates
    minima = {m.start: m for m in three_ways.diagnostics.local_minima}
    assert set(minima) == {"outside", "mincurv", "centre"}
    for m in minima.values():
        # like with like: the returned line against the start, both on the track's line (the
        # best line checked, the start included), and the objective on the sampled spline
        assert m.lap_time <= m.start_line_lap_time, m.start
        assert m.model_lap_time < m.start_lap_time, m.start
        stop = m.stop
        if m.stop.status == LineStatus.STALLED:
            assert stop.reason == StopReason.SWITCH, m.stop.message
            assert stop.promised_gain > tol * m.model_lap_time and stop.actual_change > 0.0
            assert stop.trial_step is not None and stop.switch_places is not None
            # where a gear or shift switches, the place that changes the lap time most
            assert (stop.switch_distance is None) == (stop.switch_places == 0)
        elif m.stop.status == LineStatus.CONVERGED:
            assert stop.reason in (
                StopReason.RELATIVE_GAIN,
                StopReason.SMALL_GRADIENT,
                StopReason.BOUNDS,
            ), m.stop.message
            if stop.reason == StopReason.SMALL_GRADIENT:
                assert 0.0 < stop.promised_gain <= tol * m.model_lap_time, m.stop.message
            if stop.reason == StopReason.BOUNDS:
                assert stop.promised_gain <= 0.0, m.stop.message
        else:
            assert m.stop.status == LineStatus.MAX_ITERATIONS, m.stop.message
            assert stop.reason == StopReason.ITERATION_LIMIT
            assert m.iterations == THREE_WAYS["max_iter"]
    best = min(minima.values(), key=lambda m: m.lap_time)
    assert three_ways.diagnostics.start == best.start
    assert three_ways.status == best.stop.status


def test_no_step_gains_is_a_stall_when_the_gradient_promises_a_gain(fsg, fsae):
    # the rule behind "stalled" against "converged", at the centre start, whose gradient is far
    # from small (promised gain measured: 2e-3 s, 1e-7 of the lap time is 2.4e-6 s)
    lo, hi = lambda_limits(fsg, fsae)
    options = GatesOptions(gate_step=4.0, starts="centre", max_iter=50, workers=1)
    opts = gates_options.resolve(fsg, options)
    gates = design_gates(fsg, opts.gate_step)
    lam = start_lines(fsg, fsae, ("centre",), lo, hi, None)["centre"][gates]
    problem = gates_problem._Problem(fsg, fsae, packed(fsae), gates, lam, lo, hi, opts.smoothing)
    problem.refresh(lam)
    lam = problem.project(lam)
    value, grad = problem.value_grad(lam)
    stop = gates_descent._no_step_gains(problem, lam, value, grad, opts)
    assert stop.status == LineStatus.STALLED and stop.reason == StopReason.SWITCH
    assert stop.message.startswith("stalled: no step along the gradient")
    promised = stop.promised_gain
    assert promised > 100 * opts.tol * value
    # the same gradient with a tolerance above its promise: converged, the gradient is small
    loose = gates_options.resolve(
        fsg,
        GatesOptions(
            gate_step=4.0, starts="centre", max_iter=50, tol=10 * promised / value, workers=1
        ),
    )
    stop = gates_descent._no_step_gains(problem, lam, value, grad, loose)
    assert stop.status == LineStatus.CONVERGED and stop.reason == StopReason.SMALL_GRADIENT
    assert stop.promised_gain == promised
    # every design gate at its lower bound, the gradient pushing further out: the bounds block it
    stop = gates_descent._no_step_gains(problem, problem.lo.copy(), value, np.ones_like(grad), opts)
    assert stop.status == LineStatus.CONVERGED and stop.reason == StopReason.BOUNDS


def test_max_iter_stops_with_the_best_line(fsg, fsae):
    res = optimize_gates(fsg, fsae, starts="centre", max_iter=1)
    assert res.status == LineStatus.MAX_ITERATIONS and not res.success
    assert res.iterations == 1 and len(res.history) == 2
    assert res.history[1] < res.history[0]
    assert res.diagnostics.local_minima[0].stop.reason == StopReason.ITERATION_LIMIT
    none = optimize_gates(fsg, fsae, options=GatesOptions(starts="centre", max_iter=0))
    assert none.status == LineStatus.NOT_IMPROVED and none.iterations == 0
    timed = optimize_gates(fsg, fsae, starts="centre,outside", max_time=0.3, workers=1)
    assert timed.status == LineStatus.MAX_ITERATIONS
    (only,) = timed.diagnostics.local_minima  # the second start never began
    assert only.stop.reason == StopReason.TIME_LIMIT
    both = optimize_gates(fsg, fsae, starts="centre,outside", max_time=0.3, workers=2)
    assert [m.stop.status for m in both.diagnostics.local_minima] == [LineStatus.MAX_ITERATIONS] * 2
    assert all(m.stop.reason == StopReason.TIME_LIMIT for m in both.diagnostics.local_minima)


def test_options_are_checked(fsg, fsae):
    with pytest.raises(LapsimError, match="starts"):
        optimize_gates(fsg, fsae, starts="middle")
    with pytest.raises(LapsimError, match="gate_step"):
        optimize_gates(fsg, fsae, gate_step=-1.0)
    with pytest.raises(LapsimError, match="direction"):
        optimize_gates(fsg, fsae, direction="newton")
    for bad in (0, -2, 1.5, True, "2"):
        with pytest.raises(LapsimError, match="workers must be an integer >= 1"):
            optimize_gates(fsg, fsae, workers=bad)
    with pytest.raises(
        LapsimError, match="'bogus' is not an option of method 'gates'; it takes gate_step, starts"
    ):
        optimize_line(fsg, fsae, "gates", bogus=1)


def _ring(radius=60.0, half_width=5.0, step=2.0):
    n = int(round(2 * math.pi * radius / step))
    theta = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return Track(
        name="ring",
        closed=True,
        step=step,
        x=radius * np.cos(theta),
        y=radius * np.sin(theta),
        width_left=np.full(n, half_width),
        width_right=np.full(n, half_width),
    )


def test_on_a_ring_the_fastest_line_is_the_inside_edge():
    # no aero, no drag: the lateral limit ay_max does not depend on the radius, so
    # t = 2 pi sqrt(r / ay_max) falls with r and the line hugs the inner (left,
    # counter-clockwise) edge at the car's half width plus the margin: a known optimum any
    # correct optimizer must find. The car has a load sensitivity and more roll stiffness at
    # the front, so the front axle saturates first (ay_max by hand below). A perfectly neutral
    # car (both axles at their limit at once) can neither brake nor accelerate at the limit:
    # on a ring its lap time is set by the largest curvature of the line, which is not
    # differentiable there, and a gradient method cannot start.
    k, h, track_width, mu, m = -0.2, 0.4, 1.6, 1.2, 1000.0
    track = _ring()
    car = point_mass_car(f"tire.load_sensitivity={k}", "chassis.roll_stiffness_front=0.6")
    fz0, axle = car.tire.load_ref, m * GRAVITY / 2

    def front_margin(ay):  # mu ((1 - k) A + k / Fz0 (A^2 / 2 + 2 T^2)), T = m ay h 0.6 / t
        transfer = m * ay * h * 0.6 / track_width
        capacity = mu * ((1 - k) * axle + k / fz0 * (axle**2 / 2 + 2 * transfer**2))
        return capacity - m * ay / 2

    ay_max = brentq(front_margin, 1.0, 20.0, xtol=1e-12)
    lo, hi = lambda_limits(track, car)
    starts = start_lines(track, car, ("inside", "outside"), lo, hi, None)
    assert np.all(starts["inside"] < 0.5) and np.all(starts["outside"] > 0.5)
    res = optimize_gates(track, car, starts="centre")
    assert res.success
    assert np.max(np.abs(res.lam - lo) * track.width) < 0.02  # [m]
    r_inside = 60.0 - 5.0 + 0.5 * car.chassis.width + 0.25
    assert res.lap_time == pytest.approx(2 * math.pi * math.sqrt(r_inside / ay_max), rel=2e-3)


@pytest.mark.slow
def test_gates_on_a_circuit_with_every_start():
    # Monza with the formula car: faster than the centerline and than the mincurv line
    track, car = load_track("Monza"), load_vehicle("formula")
    base = centerline(track, car).lap_time
    res = optimize_gates(track, car)  # 60 s to 100 s alone on 2 cores, 210 s on a loaded machine
    assert res.success, res.message
    assert res.lap_time < base - 3.0  # measured: 93.12 s -> 83.31 s to 83.43 s
    # it has the mincurv line (84.00 s) among its starts
    assert res.lap_time < optimize_line(track, car, "mincurv").lap_time - 0.25
    assert {m.start for m in res.diagnostics.local_minima} >= {"centre", "inside", "outside"}
    assert _within_limits(track, car, res.lam)
    assert np.all(np.diff(res.history) <= 0.0)
