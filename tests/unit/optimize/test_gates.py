"""The ``gates`` racing-line method: its spline, its lap-time gradient and the optimizer."""

from __future__ import annotations

import _thread
import json
import math
import re
import threading
import time

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from lapsim.errors import LapsimError
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize import gates_gradient as gg
from lapsim.optimize.api import centerline, optimize_line
from lapsim.optimize.common import lambda_limits, offset_to_lambda
from lapsim.optimize.gates import design_gates, optimize_gates, start_lines
from lapsim.simulate.lap import packed
from lapsim.track.catalog import load_track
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


def _fd_gradient(spline, pv, lam, h):
    eye = np.eye(spline.size)
    return np.array([(gg.lap_time(spline, pv, lam + h * e) - gg.lap_time(spline, pv, lam - h * e))
                     / (2 * h) for e in eye])


def _assert_adjoint_matches_differences(spline, pv, lam):
    """The adjoint gradient against central differences (h = 1e-5): a replay of the kernel's
    own step, the same direction (cosine > 0.99) and length (within 5 %)."""
    _, grad, info = gg.lap_time_gradient(spline, pv, lam)
    assert info.replay_error < 1e-9
    fd = _fd_gradient(spline, pv, lam, 1e-5)
    assert grad @ fd / (np.linalg.norm(grad) * np.linalg.norm(fd)) > 0.99
    assert np.linalg.norm(grad) / np.linalg.norm(fd) == pytest.approx(1.0, abs=0.05)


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
    full = gg.station_lambda(fsg, spline, lam)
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
    c, a, _ = gg.station_map(fsg, spline, lam)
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
    fd = np.array([(functional(lam + h * e) - functional(lam - h * e)) / (2 * h)
                   for e in np.eye(spline.size)])
    assert np.linalg.norm(grad - fd) < 1e-6 * np.linalg.norm(fd)


def test_replay_reproduces_the_kernel_speeds(fsg, fsae):
    # the adjoint linearizes a replay of the kernel's forward step: it must be the same step
    spline, lam = _spline(fsg, 4.0)
    _, _, info = gg.lap_time_gradient(spline, packed(fsae), lam)
    assert info.status == 0
    assert info.replay_error < 1e-9


def test_gradient_matches_brute_force_finite_differences(fsg, fsae):
    # Measured (gate_step 4 m, 77 gates, centre line): cosine 0.99998, |g| / |fd| = 0.9993 for
    # central differences with h = 1e-5 or 1e-6; with h = 1e-3 the differences jump over gear
    # switches and are meaningless (cosine 0.4), so the check uses a small h.
    spline, lam = _spline(fsg, 4.0)
    pv = packed(fsae)
    lap, _, _ = gg.lap_time_gradient(spline, pv, lam)
    assert lap == pytest.approx(gg.lap_time(spline, pv, lam), abs=1e-12)
    _assert_adjoint_matches_differences(spline, pv, lam)


def test_gradient_on_an_open_course(fsae):
    # natural spline ends, standing start: measured cosine 0.99992, |g| / |fd| = 1.004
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

    from lapsim.simulate import kernel

    for module in (kernel, gg):
        jitted = [f for f in vars(module).values()
                  if isinstance(f, CPUDispatcher) and f.py_func.__module__ == module.__name__]
        assert len(jitted) >= 8
        for f in jitted:
            assert f.targetoptions.get("nogil") is True, f.__name__
            assert type(f._cache).__name__ == "FunctionCache", f.__name__


# --- the optimizer ------------------------------------------------------------------------------
def _within_limits(track, car, lam, tol=1e-9):
    lo, hi = lambda_limits(track, car)
    return bool(np.all(lam >= lo - tol) and np.all(lam <= hi + tol))


def test_gates_beats_the_centerline_and_its_starts_on_fsg(fsg, fsae):
    base = centerline(fsg, fsae)
    res = optimize_gates(fsg, fsae, starts="centre,outside")
    assert res.method == "gates"
    assert res.status == "converged" and res.success
    assert res.lap_time < base.lap_time - 1.0  # measured: 23.54 s -> about 19.6 s
    minima = res.extra["local_minima"]
    assert [m["start"] for m in minima] != [] and len(minima) == 2
    assert [m["lap_time_s"] for m in minima] == sorted(m["lap_time_s"] for m in minima)
    assert minima[0]["distinct"] and minima[0]["lap_time_s"] == pytest.approx(res.lap_time)
    for m in minima:
        assert m["lap_time_s"] < m["start_lap_time_s"]
    assert np.all(np.diff(res.history) <= 0.0)
    assert res.history[-1] < res.history[0]
    assert _within_limits(fsg, fsae, res.lam)
    assert res.lap.lap_time == pytest.approx(res.lap_time)
    json.dumps(res.summary())  # the CLI writes it to summary.json


def test_an_interrupt_returns_the_best_line_so_far(fsg, fsae):
    seen = []

    def progress(info):
        seen.append(info)
        if info["iteration"] == 3:
            raise KeyboardInterrupt

    res = optimize_gates(fsg, fsae, starts="centre", progress=progress)
    assert res.status == "interrupted" and not res.success
    assert {"iteration", "lap_time", "start", "message"} <= set(seen[0])
    assert len(res.history) == 4  # the start and three iterations
    assert _within_limits(fsg, fsae, res.lam)
    assert res.lap_time < centerline(fsg, fsae).lap_time


def test_an_interrupting_callback_stops_every_parallel_start(fsg, fsae):
    # the callback runs in the worker threads, one call at a time; KeyboardInterrupt raised in
    # it by one start stops the other at its next lap simulation
    seen, active, overlaps = [], [0], []

    def progress(info):
        active[0] += 1
        overlaps.append(active[0])
        time.sleep(1e-4)  # give another thread the chance to enter if it could
        seen.append(info)
        active[0] -= 1
        if info["start"] == "outside" and info["iteration"] == 3:
            raise KeyboardInterrupt

    res = optimize_gates(fsg, fsae, starts="centre,outside", workers=2, progress=progress)
    assert res.status == "interrupted" and not res.success
    assert max(overlaps) == 1
    assert {info["start"] for info in seen} == {"centre", "outside"}
    assert all(info["starts_total"] == 2 and info["best_lap_time"] <= info["lap_time"]
               for info in seen)
    minima = {m["start"]: m for m in res.extra["local_minima"]}
    assert minima["outside"]["iterations"] == 3
    assert minima["centre"]["status"] == minima["outside"]["status"] == "interrupted"
    assert minima["centre"]["iterations"] < 100  # measured: 118 to converge
    assert _within_limits(fsg, fsae, res.lam)
    assert res.lap_time < centerline(fsg, fsae).lap_time


def test_ctrl_c_in_the_calling_thread_stops_every_worker(fsg, fsae):
    # Ctrl-C reaches the main thread only: it sets the stop flag, every start returns its best
    # iterate so far, the result is the best of them
    fired = threading.Event()

    def progress(info):
        if info["iteration"] == 3 and not fired.is_set():
            fired.set()
            _thread.interrupt_main()  # as if Ctrl-C were pressed now

    res = optimize_gates(fsg, fsae, starts="centre,outside", workers=2, progress=progress)
    assert fired.is_set()
    assert res.status == "interrupted" and not res.success
    minima = res.extra["local_minima"]
    assert len(minima) == 2 and all(m["status"] == "interrupted" for m in minima)
    assert all(m["iterations"] < 100 for m in minima)  # measured: 118 and 149 to converge
    assert _within_limits(fsg, fsae, res.lam)
    assert np.all(np.diff(res.history) <= 0.0)


def test_an_error_in_one_start_stops_the_others_and_is_raised(fsg, fsae):
    seen = []

    def progress(info):
        seen.append((info["start"], info["iteration"]))
        if info["start"] == "outside" and info["iteration"] == 2:
            raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        optimize_gates(fsg, fsae, starts="centre,outside", workers=2, progress=progress)
    assert max(it for start, it in seen if start == "centre") < 100  # 118 to converge


#: Three starts on fsg that end in three ways (design gates every 4 m; measured: mincurv
#: converges after 15 iterations, outside stalls after 45, centre stops at max_iter).
THREE_WAYS = dict(starts="outside,mincurv,centre", gate_step=4.0, max_iter=50)


@pytest.fixture(scope="module")
def three_ways(fsg, fsae):
    return optimize_gates(fsg, fsae, workers=1, **THREE_WAYS)


def test_the_result_does_not_depend_on_the_number_of_workers(fsg, fsae, three_ways):
    def key(res):
        return [(m["start"], m["lap_time_s"], m["model_lap_time_s"], m["iterations"],
                 m["status"], m["message"], m["lam_fingerprint"]) for m in
                res.extra["local_minima"]]

    ref = three_ways
    assert ref.extra["workers"] == 1
    assert {m["status"] for m in ref.extra["local_minima"]} == {
        "converged", "stalled", "max_iterations"}
    res = optimize_gates(fsg, fsae, workers=3, **THREE_WAYS)  # more threads than cores here
    assert res.extra["workers"] == 3
    assert key(res) == key(ref)
    assert np.array_equal(res.lam, ref.lam) and np.array_equal(res.history, ref.history)
    assert res.lap_time == ref.lap_time and res.message == ref.message
    assert res.extra["lap_evaluations"] == ref.extra["lap_evaluations"]


def test_a_stall_at_a_gear_switch_is_not_called_converged(three_ways):
    # measured: after 45 iterations from the outside start no step gains, although the
    # smallest trial step (1.1e-4 in lambda) should gain 1.4 ms to first order: it costs
    # +0.22 s, a shift switches at two places
    minima = {m["start"]: m for m in three_ways.extra["local_minima"]}
    stall = minima["outside"]
    assert stall["status"] == "stalled"
    assert stall["message"].startswith("stalled: no step along the gradient gains")
    match = re.search(r"should gain ([0-9.e-]+) s and changes the lap time by ([-+0-9.e]+) s",
                      stall["message"])
    assert match and float(match[1]) > 1e-7 * stall["lap_time_s"] and float(match[2]) > 0.0
    assert "the gear choice or a shift switches" in stall["message"]
    assert stall["lap_time_s"] < stall["start_lap_time_s"]
    assert minima["mincurv"]["status"] == "converged"  # gradient small: no step to be had
    assert re.search("projected gradient small|the bounds block the gradient",
                     minima["mincurv"]["message"])
    assert three_ways.extra["start"] == "mincurv" and three_ways.status == "converged"


def test_max_iter_stops_with_the_best_line(fsg, fsae):
    res = optimize_gates(fsg, fsae, starts="centre", max_iter=1)
    assert res.status == "max_iterations" and not res.success
    assert res.iterations == 1 and len(res.history) == 2
    assert res.history[1] < res.history[0]
    none = optimize_gates(fsg, fsae, starts="centre", max_iter=0)
    assert none.status == "not_improved" and none.iterations == 0
    timed = optimize_gates(fsg, fsae, starts="centre,outside", max_time=0.3, workers=1)
    assert timed.status == "max_iterations" and "time limit" in timed.message
    assert len(timed.extra["local_minima"]) == 1  # the second start never began
    both = optimize_gates(fsg, fsae, starts="centre,outside", max_time=0.3, workers=2)
    assert [m["status"] for m in both.extra["local_minima"]] == ["max_iterations"] * 2
    assert all("time limit" in m["message"] for m in both.extra["local_minima"])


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
    with pytest.raises(LapsimError, match="unexpected keyword"):
        optimize_line(fsg, fsae, "gates", bogus=1)


def _ring(radius=60.0, half_width=5.0, step=2.0):
    n = int(round(2 * math.pi * radius / step))
    theta = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return Track(name="ring", closed=True, step=step, x=radius * np.cos(theta),
                 y=radius * np.sin(theta), width_left=np.full(n, half_width),
                 width_right=np.full(n, half_width))


def test_on_a_ring_the_fastest_line_is_the_inside_edge():
    # no aero, constant friction: t = 2 pi sqrt(r / (mu g)) falls with r, so the line hugs the
    # inner (left, counter-clockwise) edge at the car's half width plus the margin
    track, car = _ring(), point_mass_car()
    lo, hi = lambda_limits(track, car)
    starts = start_lines(track, car, ("inside", "outside"), lo, hi, None)
    assert np.all(starts["inside"] < 0.5) and np.all(starts["outside"] > 0.5)
    res = optimize_gates(track, car, starts="centre")
    assert res.success
    assert np.max(np.abs(res.lam - lo) * track.width) < 0.02  # [m]
    r_inside = 60.0 - 5.0 + 0.5 * car.chassis.width + 0.25
    assert res.lap_time == pytest.approx(2 * math.pi * math.sqrt(r_inside / (1.2 * GRAVITY)),
                                         rel=2e-3)


@pytest.mark.slow
def test_gates_on_a_circuit_with_every_start():
    # Monza with the formula car: faster than the centerline and than the mincurv line
    track, car = load_track("Monza"), load_vehicle("formula")
    base = centerline(track, car).lap_time
    res = optimize_gates(track, car)
    assert res.solve_time < 300.0
    assert res.lap_time < base - 3.0
    assert {m["start"] for m in res.extra["local_minima"]} >= {"centre", "inside", "outside"}
    assert _within_limits(track, car, res.lam)
    assert np.all(np.diff(res.history) <= 0.0)
