"""``mintime``: the minimum-lap-time racing line as an optimal control problem (CasADi, IPOPT).

The car's models are in :mod:`lapsim.optimize.ocp_models`, the transcription in
:mod:`lapsim.optimize.ocp_nlp`; this module builds the grid, the start and the bounds, runs
the point-mass (and, for ``"load_transfer"``, then the double-track) solve and returns the
line on the track's gates. The method, its equations, references and measured figures:
``docs/methods/mintime.md``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim import interrupt
from lapsim.errors import LapsimError
from lapsim.optimize.common import (
    grid_step,
    lambda_limits,
    lateral_limits,
    make_result,
    offset_to_lambda,
)
from lapsim.optimize.diagnostics import MintimeDiagnostics
from lapsim.optimize.options import MODELS, WARM_STARTS, MintimeOptions
from lapsim.optimize.result import LineStatus
from lapsim.track.geometry import fit_spline

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

_log = logging.getLogger(__name__)

__all__ = ["MODELS", "WARM_STARTS", "MintimeOptions", "default_grid_step", "optimize_mintime"]

#: Default optimization grid step of each model. [m]
DEFAULT_STEP = {"point_mass": 2.0, "load_transfer": 3.0}
#: Gaussian smoothing of the grid's reference line, in stations (see :func:`_grid`). [-]
SMOOTHING = 1.0
#: Step of the dense curve on which lines are cut with the gates. [m]
CUT_STEP = 0.25
#: How far, in points of the line, from the point abreast of a gate its crossing is sought. [-]
CUT_WINDOW = 4
#: Share of the point-mass speeds the load-transfer model starts from. [-]
DOUBLE_TRACK_START = 0.95
#: Inset of the optimization's lateral bounds from the track's limit lines, so that the line
#: mapped back onto the track's gates needs no clipping there (see :func:`_grid_limits`). [m]
LIMIT_BUFFER = 0.05
#: Half length of the bump that moves a line back inside a limit it crosses. [m]
EASE_LENGTH = 20.0


def optimize_mintime(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress=None,
    options: MintimeOptions | None = None,
    **keywords: Any,
) -> LineResult[MintimeDiagnostics]:
    """Minimum-lap-time line and speed profile by optimal control.

    Parameters
    ----------
    track : Track
        A closed circuit (flying lap) or an open course (from 1 m/s, see above).
    vehicle : Vehicle
        The car. The load-transfer model needs ``chassis.yaw_inertia`` and
        ``tire.magic_formula``.
    margin : float, optional
        Clearance between the car's side and the track edge, default 0.25 m. [m]
    progress : callable, optional
        Called after every IPOPT iteration with a dict: ``iteration``, ``lap_time`` (the
        optimal control lap time of the iterate) [s], ``infeasibility`` (largest constraint
        violation, scaled) [-], ``message``. Raising KeyboardInterrupt in it stops the solve
        like Ctrl-C does.
    options : MintimeOptions, optional
        ``model``, ``step``, ``warm_start``, ``max_iter``, ``tol``, ``verbose`` (see
        :class:`~lapsim.optimize.options.MintimeOptions`), default ``MintimeOptions()``.
    **keywords
        The fields of :class:`~lapsim.optimize.options.MintimeOptions`, set on top of
        ``options`` (``optimize_mintime(track, car, model="load_transfer")``).

    Returns
    -------
    LineResult
        ``iterations`` counts IPOPT iterations; ``history`` is the optimal control lap time
        of every iterate (each stage's start included) [s]. ``diagnostics``
        (:class:`~lapsim.optimize.diagnostics.MintimeDiagnostics`) holds ``lap_time_ocp``
        (the optimal control lap time) and ``lap_time_sim`` (the lap simulation on the line)
        [s], ``model``, ``ipopt_iterations``, ``ipopt_status``, ``step`` [m], ``warm_start``,
        ``lap_time_start`` and the times ``time_warm_start``, ``time_build``, ``time_ipopt``
        [s]; the load-transfer model adds ``ipopt_iterations_point_mass`` and
        ``lap_time_ocp_point_mass``.

        A stopped, failed or interrupted (Ctrl-C) solve returns ``success=False``, status
        ``"max_iterations"``, ``"solver_failed"`` or ``"interrupted"`` and the fastest line by
        lap simulation among the start and each stage's last and best feasible iterate. A
        converged point-mass solve whose line re-simulates no faster than the start returns
        the start with status ``"not_improved"``.

    Raises
    ------
    LapsimError
        An unknown option value or (load transfer) a vehicle without
        ``chassis.yaw_inertia`` or ``tire.magic_formula``.

    Examples
    --------
    >>> from lapsim import load_track, load_vehicle, optimize_line
    >>> car = load_vehicle("tum-research-car")
    >>> res = optimize_line(load_track("berlin_2018"), car, "mintime")
    >>> round(res.diagnostics.lap_time_ocp), round(res.lap_time)
    (86, 86)
    """
    started = time.perf_counter()
    opts = MintimeOptions.build(options, keywords)
    model, warm_start, max_iter = opts.model, opts.warm_start, opts.max_iter
    step = default_grid_step(track, model) if opts.step is None else opts.step
    from importlib import import_module

    from lapsim.optimize import ocp_models
    from lapsim.optimize.methods import METHODS
    from lapsim.optimize.ocp_nlp import Problem

    point_mass = ocp_models.PointMass.from_vehicle(vehicle)
    ocp = point_mass if model == "point_mass" else ocp_models.DoubleTrack.from_vehicle(vehicle)
    try:
        module, name = METHODS[warm_start]
        start = getattr(import_module(module), name)(track, vehicle, margin=margin)
    except KeyboardInterrupt:
        start = None
    if start is None or start.status == LineStatus.INTERRUPTED or interrupt.requested():
        lam = offset_to_lambda(track, np.zeros(len(track))) if start is None else start.lam
        which = "reference line" if start is None else f"{warm_start} start's best line"
        return make_result(
            track,
            vehicle,
            "mintime",
            lam,
            status=LineStatus.INTERRUPTED,
            message=f"interrupted in the {warm_start} warm start; returning the {which}",
            iterations=0,
            started=started,
            diagnostics=MintimeDiagnostics(model=model, warm_start=warm_start),
        )
    time_warm_start = time.perf_counter() - started
    stages = []
    try:
        grid = _grid(track, step)
        n_min, n_max = _grid_limits(track, grid, vehicle, margin)
        guess = first_guess = _guess_on_grid(track, grid, start, n_min, n_max)
        solve = {"tol": opts.tol, "verbose": opts.verbose, "progress": progress}
        fixed = None if track.closed else {"v": ocp_models.SPEED_MIN}
        if model == "load_transfer":
            # the point mass on the same grid first: its line and speeds are a far better
            # start for the double track than the mincurv line (about half the iterations)
            stages.append(
                Problem(point_mass, grid, n_min, n_max, guess, fixed).solve(
                    max_iter=max_iter, **solve
                )
            )
            if stages[0].status == LineStatus.CONVERGED:
                guess = _guess_from_point_mass(point_mass, grid, stages[0].values)
        if interrupt.requested():
            raise KeyboardInterrupt
        if not stages or stages[0].status in (LineStatus.CONVERGED, LineStatus.SOLVER_FAILED):
            budget = max_iter - sum(stage.iterations for stage in stages)
            stages.append(
                Problem(ocp, grid, n_min, n_max, guess, fixed).solve(
                    max_iter=max(budget, 0), **solve
                )
            )
        if (
            len(stages) == 2
            and guess is not first_guess
            and stages[1].status == LineStatus.SOLVER_FAILED
            and not interrupt.requested()
        ):
            # the point-mass solution is the better start nearly always, but not always (on
            # Shanghai IPOPT finds the double track infeasible from it): once more from the
            # warm start's line, which is a feasible line of the track
            budget = max_iter - sum(stage.iterations for stage in stages)
            stages.append(
                Problem(ocp, grid, n_min, n_max, first_guess, fixed).solve(
                    max_iter=max(budget, 0), **solve
                )
            )
    except KeyboardInterrupt:  # while building a problem (IPOPT's own stop is handled there)
        if not stages:
            return make_result(
                track,
                vehicle,
                "mintime",
                start.lam,
                status=LineStatus.INTERRUPTED,
                message=f"interrupted before IPOPT started; returning the {warm_start} start",
                iterations=0,
                started=started,
                diagnostics=MintimeDiagnostics(
                    model=model, warm_start=warm_start, time_warm_start=time_warm_start
                ),
            )
        stages[-1].status, stages[-1].message = LineStatus.INTERRUPTED, "interrupted"
    outcome = stages[-1]
    iterations = sum(stage.iterations for stage in stages)
    history = [t for stage in stages for t in stage.history]

    def lam_of(values):
        return _to_track_lambda(track, grid, vehicle, margin, values["n"])

    lam = lam_of(outcome.values)
    status, message = outcome.status, outcome.message
    if len(stages) == 3:
        message = (
            f"point mass: {stages[0].message}; load transfer from its solution: "
            f"{stages[1].message}; from the {warm_start} start: {message}"
        )
    elif len(stages) == 2:
        message = f"point mass: {stages[0].message}; load transfer: {message}"
    elif model == "load_transfer":
        message = f"point-mass stage: {message}; the load-transfer model was not solved"
    if status != LineStatus.CONVERGED:
        lam, which = _best_line(track, vehicle, stages, lam_of, start)
        message += f"; returning {which}"
    two_stages = model == "load_transfer"
    diagnostics = MintimeDiagnostics(
        model=model,
        step=grid_step(grid),
        warm_start=warm_start,
        lap_time_ocp=outcome.lap_time,
        ipopt_iterations=iterations,
        ipopt_status=outcome.ipopt_status,
        lap_time_start=start.lap_time,
        time_warm_start=time_warm_start,
        time_ipopt=sum(stage.solve_time for stage in stages),
        time_build=sum(stage.build_time for stage in stages),
        ipopt_iterations_point_mass=stages[0].iterations if two_stages else None,
        lap_time_ocp_point_mass=stages[0].lap_time if two_stages else None,
    )
    result = make_result(
        track,
        vehicle,
        "mintime",
        lam,
        status=status,
        message=message,
        iterations=iterations,
        started=started,
        history=history,
        diagnostics=diagnostics,
    )
    result = replace(result, diagnostics=replace(diagnostics, lap_time_sim=result.lap_time))
    # the lap simulation judges lines with the point mass's physics: only there is a line that
    # re-simulates slower than the start a worse line (the load-transfer model may rightly
    # prefer a line the point mass drives more slowly)
    # (an equal time is a start that was optimal already, a straight say: the solve stands)
    if (
        model == "point_mass"
        and status == LineStatus.CONVERGED
        and result.lap_time > start.lap_time * (1.0 + 1e-9)
    ):
        return make_result(
            track,
            vehicle,
            "mintime",
            start.lam,
            status=LineStatus.NOT_IMPROVED,
            message=(
                f"IPOPT converged, but the line re-simulates in {result.lap_time:.3f} s, not "
                f"faster than the {warm_start} start ({start.lap_time:.3f} s); returning the "
                "start"
            ),
            iterations=iterations,
            started=started,
            history=history,
            diagnostics=replace(diagnostics, lap_time_sim=start.lap_time),
        )
    return result


def default_grid_step(track: Track, model: str) -> float:
    """The optimization grid step used when none is given: 2 m (point mass) or 3 m (load
    transfer) on circuits, scaled by the track kind's station spacing elsewhere (0.5 m and
    0.75 m on Formula Student courses, whose corners are a few metres in radius). [m]"""
    from lapsim.track.track import default_step

    return DEFAULT_STEP[model] * default_step(track.kind) / default_step("circuit")


# --- the grid, the warm start and mapping lines between the grid and the track's gates -------


def _grid(track: Track, step: float) -> Track:
    """The track resampled at ``step`` with its reference line smoothed, widths kept.

    The optimal control model integrates the curvature of the reference line; where that is
    noisy from station to station (real circuits: the racetrack-database lines jitter by a few
    millimetres) the trapezoidal rule averages the noise away, and a line drawn as offsets
    from the noisy reference would carry the jitter the model never saw. So the grid's
    reference line is a Gaussian-smoothed copy (``SMOOTHING`` stations), with the widths
    measured again to the same boundaries; lines move between it and the track's gates as
    curves (:func:`_cut`), not as offsets. An open course keeps its two end points, so the
    grid starts and ends on the track's first and last gates.
    """
    from scipy.ndimage import gaussian_filter1d

    from lapsim.errors import TrackError
    from lapsim.track.path import Path
    from lapsim.track.track import Track as TrackType

    closed = bool(track.closed)
    base = track if abs(grid_step(track) - step) < 1e-6 * step else track.resampled(step)
    mode = "wrap" if closed else "nearest"
    x = gaussian_filter1d(base.x, SMOOTHING, mode=mode)
    y = gaussian_filter1d(base.y, SMOOTHING, mode=mode)
    if not closed:
        x[[0, -1]], y[[0, -1]] = base.x[[0, -1]], base.y[[0, -1]]
    points = np.column_stack([x, y])
    try:
        normal = Path.from_samples(x, y, closed).normal
        width_left = np.einsum("ij,ij->i", base.left_boundary - points, normal)
        width_right = np.einsum("ij,ij->i", points - base.right_boundary, normal)
        return TrackType(
            name=base.name,
            closed=closed,
            step=base.step,
            x=x,
            y=y,
            width_left=width_left,
            width_right=width_right,
            source=base.source,
            kind=base.kind,
        )
    except TrackError:  # pragma: no cover - smoothing a valid track keeps it valid
        _log.info(
            "%s: the smoothed reference line is not a valid track; using it unsmoothed", track.name
        )
        return base


def _cut(track: Track, points: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Where the curve through ``points`` crosses each gate of ``track``, as the distance
    from the gate's left end. [m]

    The curve is the cubic spline through the points that the lap simulation fits through a
    line's points (periodic on a closed track, not-a-knot ends on an open one). Each gate is
    cut only within ``CUT_WINDOW`` points of ``near`` (the index, fractional, of the point
    abreast of that gate), so a course that crosses itself (a skidpad's figure eight) is cut
    on the right pass. The crossing is found on a dense polyline of that stretch, then made
    exact on the spline by Newton steps, so a line moved onto other gates keeps its shape.
    """
    closed = bool(track.closed)
    spline = fit_spline(np.asarray(points, dtype=float), closed)
    knots, end = spline.x, spline.x[-1]
    count = len(points)
    left = track.left_boundary
    span = track.right_boundary - left
    width = np.hypot(span[:, 0], span[:, 1])
    direction = span / width[:, None]
    # a window of parameters around the expected one: CUT_WINDOW knots each way, sampled densely
    knot_index = np.arange(knots.size, dtype=float)
    spacing = float(np.max(np.diff(knots)))
    offsets = np.linspace(
        -CUT_WINDOW * spacing,
        CUT_WINDOW * spacing,
        2 * int(np.ceil(CUT_WINDOW * spacing / CUT_STEP)) + 1,
    )
    centre = np.interp(np.asarray(near, dtype=float) % count if closed else near, knot_index, knots)
    t = centre[:, None] + offsets[None, :]
    t = t % end if closed else np.clip(t, 0.0, end)
    dense = spline(t)  # (gates, samples, 2)
    # signed distance of each sample from the gate's line; a crossing is a change of sign
    rel = dense - left[:, None, :]
    side = rel[..., 0] * direction[:, None, 1] - rel[..., 1] * direction[:, None, 0]
    along = rel[..., 0] * direction[:, None, 0] + rel[..., 1] * direction[:, None, 1]
    change = side[:, :-1] * side[:, 1:] <= 0.0
    denom = side[:, :-1] - side[:, 1:]
    divisible = change & (denom != 0.0)
    frac = np.clip(
        np.where(divisible, side[:, :-1] / np.where(divisible, denom, 1.0), 0.0), 0.0, 1.0
    )
    hit = along[:, :-1] + frac * (along[:, 1:] - along[:, :-1])
    inside = change & (hit >= -0.5 * width[:, None]) & (hit <= 1.5 * width[:, None])
    mid = offsets.size // 2
    score = np.where(inside, np.abs(np.arange(offsets.size - 1) + 0.5 - mid), np.inf)
    best = np.argmin(score, axis=1)
    found = np.isfinite(score[np.arange(best.size), best])
    rows = np.arange(best.size)
    t_hit = t[rows, best] + frac[rows, best] * (t[rows, best + 1] - t[rows, best])
    distance = hit[rows, best]
    if not found.all():  # a gate the curve misses: only just beyond the ends of an open line
        good = np.flatnonzero(found)
        bad = np.flatnonzero(~found)
        period = len(track) if closed else None
        distance[bad] = np.interp(bad, good, distance[good], period=period)
        t_hit[bad] = np.interp(bad, good, t_hit[good], period=period)

    def on_curve(t):  # the parameter wraps on a closed curve and stays on an open one
        return t % end if closed else np.clip(t, 0.0, end)

    def cross(a, b):
        return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

    t = t_hit
    for _ in range(3):
        offset = spline(on_curve(t)) - left
        slope = cross(spline(on_curve(t), 1), direction)
        t = t - cross(offset, direction) / np.where(np.abs(slope) > 1e-12, slope, 1e-12)
    exact = np.einsum("ij,ij->i", spline(on_curve(t)) - left, direction)
    # keep the polyline result where Newton wandered off (never seen on real lines)
    distance = np.where(np.abs(exact - distance) < 2.0 * CUT_STEP, exact, distance)
    return np.clip(distance, 0.0, width)


def _abreast(gates: Track, points_of: Track) -> np.ndarray:
    """For each station of ``gates``, the (fractional) index of the station of ``points_of``
    at the same share of the course length: the point of a line on ``points_of`` that lies
    abreast of the gate, near enough for :func:`_cut`'s window. [-]"""
    share = gates.distance / gates.length
    return np.interp(
        share * points_of.length, points_of.distance, np.arange(len(points_of), dtype=float)
    )


def _guess_on_grid(track, grid, start, n_min, n_max):
    """The start line (lambda per track gate) and its simulated lap, on the grid stations."""
    from lapsim.optimize.ocp_models import Guess

    cut = _cut(grid, track.gate_point(start.lam), _abreast(grid, track))
    offset = np.clip(grid.width_left - cut, n_min, n_max)
    s = grid.distance
    if grid.closed:
        ds = np.roll(s, -1) - np.roll(s, 1)
        ds[0] += grid.length
        ds[-1] += grid.length
        slope = (np.roll(offset, -1) - np.roll(offset, 1)) / ds
    else:
        slope = np.gradient(offset, s)
    heading = np.arctan2(slope, 1.0 - offset * grid.curvature)
    # where each station's point lies along the simulated path (chord length, scaled)
    points = np.column_stack([grid.x, grid.y]) + offset[:, None] * grid.normal
    if grid.closed:
        chords = np.hypot(*np.diff(np.vstack([points, points[:1]]), axis=0).T)
        along = np.concatenate([[0.0], np.cumsum(chords)[:-1]])
    else:
        chords = np.hypot(*np.diff(points, axis=0).T)
        along = np.concatenate([[0.0], np.cumsum(chords)])
    along *= start.path.length / chords.sum()
    lap = start.lap
    period = start.path.length if grid.closed else None

    def at(values):
        return np.interp(along, lap.distance, values, period=period)

    return Guess(
        offset=offset,
        heading=heading,
        speed=at(lap.speed),
        accel_long=at(lap.accel_long),
        accel_lat=at(lap.accel_lat),
        curvature=at(lap.curvature),
    )


def _guess_from_point_mass(point_mass, grid, values):
    """A :class:`~lapsim.optimize.ocp_models.Guess` from the point-mass solution.

    The speeds are scaled by ``DOUBLE_TRACK_START``: the point mass corners a few per cent
    faster than the double track can (its tyres share one ellipse, no yaw balance), and IPOPT
    gets on faster from a start inside the limits than from one beyond them (on the
    handling_track 81 iterations instead of 147, for the same lap time to 0.03 %).
    """
    from lapsim.optimize.ocp_models import Guess
    from lapsim.vehicle.loads import resistance

    v = values["v"]
    factor = DOUBLE_TRACK_START
    fx = values["fd"] + values["fb"]
    return Guess(
        offset=values["n"],
        heading=values["xi"],
        speed=factor * v,
        accel_long=factor**2 * (fx - resistance(point_mass.params, v)) / point_mass.mass,
        accel_lat=factor**2 * values["ay"],
        curvature=values["ay"] / (v * v),
    )


def _grid_limits(track: Track, grid: Track, vehicle, margin) -> tuple[np.ndarray, np.ndarray]:
    """Offsets on the grid's stations between which the car stays within the track's own
    lambda limits, less :data:`LIMIT_BUFFER`. [m]

    The track's limit lines (its gates at the lambda limits) are cut with the grid's gates:
    the grid's reference line is smoothed, so its gates point a little differently, and the
    same clearance measured along them would let the line cross the track's limits by a few
    centimetres, which the final clip to the limits then bends into curvature spikes that the
    lap simulation must brake for.
    """
    lateral_limits(grid, vehicle, margin)  # the car fits the grid (a clear error if not)
    lam_lo, lam_hi = lambda_limits(track, vehicle, margin)
    near = _abreast(grid, track)
    to_left = _cut(grid, track.gate_point(lam_lo), near)
    to_right = _cut(grid, track.gate_point(lam_hi), near)
    n_max = grid.width_left - to_left - LIMIT_BUFFER
    n_min = grid.width_left - to_right + LIMIT_BUFFER
    middle = 0.5 * (n_min + n_max)
    return np.minimum(n_min, middle), np.maximum(n_max, middle)


def _to_track_lambda(track, grid, vehicle, margin, offset):
    """Lambda per track gate of the line with ``offset`` at the grid stations.

    Where the line still crosses a limit (by a few centimetres, where the track's width has a
    notch narrower than the grid's station spacing), it is moved back by a smooth bump
    (:func:`_ease_into_limits`), not clipped: a clip is a kink, whose curvature spike the lap
    simulation must brake for.
    """
    points = np.column_stack([grid.x, grid.y]) + np.asarray(offset)[:, None] * grid.normal
    lam = _cut(track, points, _abreast(track, grid)) / track.width
    lam_left, lam_right = lambda_limits(track, vehicle, margin)
    return _ease_into_limits(track, lam, lam_left, lam_right)


def _ease_into_limits(track, lam, lo, hi) -> np.ndarray:
    """``lam`` moved inside ``[lo, hi]`` by raised-cosine bumps :data:`EASE_LENGTH` long each
    side of every gate that crosses a limit, as large there as the crossing. [-]"""
    over_lo = np.maximum(lo - lam, 0.0)
    over_hi = np.maximum(lam - hi, 0.0)
    if not (over_lo.any() or over_hi.any()):
        return lam
    n = len(lam)
    half = max(int(np.ceil(EASE_LENGTH / grid_step(track))), 1)
    reach = np.arange(-half, half + 1)
    bump = 0.5 * (1.0 + np.cos(np.pi * reach / (half + 1)))
    out = lam.copy()
    for over, sign in ((over_lo, 1.0), (over_hi, -1.0)):
        push = np.zeros(n)
        for i in np.flatnonzero(over):
            idx = i + reach
            if track.closed:
                idx %= n
            else:
                keep = (idx >= 0) & (idx < n)
                idx, w = idx[keep], bump[keep]
                push[idx] = np.maximum(push[idx], over[i] * w)
                continue
            push[idx] = np.maximum(push[idx], over[i] * bump)
        out += sign * push
    return np.clip(out, lo, hi)


def _best_line(track, vehicle, stages, lam_of, start):
    """The fastest, by lap simulation, of the start line and of every stage's last and best
    feasible iterate (the lap simulation's point-mass physics is the common yardstick)."""
    from lapsim.simulate.lap import simulate_lap

    candidates = []
    for stage in stages:
        candidates.append((f"the last iterate of the {stage.model} stage", stage.values))
        if stage.best_values is not None:
            candidates.append(
                (
                    f"the best feasible iterate of the {stage.model} stage "
                    f"(iteration {stage.best_iteration})",
                    stage.best_values,
                )
            )
    best_name, best_lam, best_time = f"the {start.method} start", start.lam, start.lap_time
    for name, values in candidates:
        lam = lam_of(values)
        try:
            lap_time = simulate_lap(track, vehicle, line=np.clip(lam, 0.0, 1.0)).lap_time
        except LapsimError:
            continue
        if lap_time < best_time:
            best_name, best_lam, best_time = name, lam, lap_time
    return best_lam, f"{best_name}, the fastest line found ({best_time:.3f} s simulated)"
