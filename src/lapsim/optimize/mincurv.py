"""``mincurv``: the minimum-curvature racing line, a curvature QP re-linearized until the
linearized curvature agrees with the spline's.

Each re-linearization builds the QP of :mod:`lapsim.optimize.curvature_qp` at the current
line, shortens its step until the actual objective decreases (Armijo) and moves the line; an
optional coarser set of optimized gates is expanded back to every gate. The model, equations,
references and measured figures: ``docs/methods/mincurv.md``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim import interrupt
from lapsim.errors import LapsimError
from lapsim.optimize.common import lambda_limits, make_result, offset_to_lambda
from lapsim.optimize.curvature_qp import (
    KAPPA_SCALE,
    ClarabelSettings,
    curvature_model,
    solve_curvature_qp,
    spline_state,
)
from lapsim.optimize.diagnostics import MincurvDiagnostics
from lapsim.optimize.options import MincurvOptions
from lapsim.optimize.result import LineStatus
from lapsim.track import geometry
from lapsim.track.cubic import CubicSpline

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

__all__ = ["mincurv"]

Progress = Callable[[dict[str, Any]], None]

LINE_SEARCH_HALVINGS = 8


def _line_search(state, slope, lam, move, lo, hi, left, gate, closed):
    """Backtracking (Armijo) on the actual objective ``sum w kappa^2`` [1/m] along
    ``lam + alpha move`` from the line of ``state``, ``slope`` its linearized derivative
    at ``alpha = 0`` [1/m]: ``(alpha, lam, state)`` of the accepted step; ``alpha = 0`` if
    none decreases it."""
    j0 = state.objective
    slope = min(slope, 0.0)
    alpha = 1.0
    for _ in range(LINE_SEARCH_HALVINGS + 1):
        trial = np.clip(lam + alpha * move, lo, hi)
        new = spline_state(left + trial[:, None] * gate, closed)
        if new.objective <= j0 + 1e-4 * alpha * slope:
            return alpha, trial, new
        alpha *= 0.5
    return 0.0, lam, state


def _gate_subset(track: Track, step: float | None) -> np.ndarray:
    """Indices of the gates to optimize on: all, or about one per ``step`` [m]."""
    n = len(track)
    if step is None:
        return np.arange(n)
    k = max(1, int(round(step * (n if track.closed else n - 1) / track.length)))
    if track.closed:
        m = max(8, int(round(n / k)))
        return np.unique(np.round(np.linspace(0, n, m, endpoint=False)).astype(int))
    return np.unique(
        np.round(np.linspace(0, n - 1, max(4, int(round((n - 1) / k)) + 1))).astype(int)
    )


def _expand(track: Track, idx: np.ndarray, lam_sub: np.ndarray, lo, hi) -> np.ndarray:
    """Lambda at every gate of the spline through the points at the gates ``idx`` (where it
    crosses each gate), pushed back inside ``[lo, hi]`` by a smooth shift where it bulges out
    between them (a plain clip would leave kinks, seconds slower in the lap simulation)."""
    if len(idx) == len(track):
        return np.clip(lam_sub, lo, hi)
    s = track.distance
    f = (
        CubicSpline(
            np.append(s[idx], track.length),
            np.append(lam_sub, lam_sub[0])[:, None],
            bc_type="periodic",
        )
        if track.closed
        else CubicSpline(s[idx], lam_sub[:, None])
    )
    gate = track.gate_right - track.gate_left
    width = np.hypot(gate[:, 0], gate[:, 1])
    sub = track.gate_left[idx] + lam_sub[:, None] * gate[idx]
    dense = geometry.resample_points(sub, track.closed, 0.25 * track.step).points
    hit = geometry.distance_along_rays(track.gate_left, gate / width[:, None], dense, track.closed)
    lam = np.where(np.isfinite(hit), hit / width, f(s)[:, 0])  # f: where no crossing is found
    half = int(np.ceil(len(track) / len(idx)))  # gates from one optimized gate to the next
    mode = "wrap" if track.closed else "edge"
    for _ in range(4):
        over, under = np.maximum(lam - hi, 0.0), np.maximum(lo - lam, 0.0)
        if not (np.any(over > 0) or np.any(under > 0)):
            break
        lam = lam - _smooth_cover(over, half, mode) + _smooth_cover(under, half, mode)
    return np.clip(lam, lo, hi)


def _smooth_cover(v: np.ndarray, half: int, mode: str) -> np.ndarray:
    """A smooth function >= ``v``: ``v`` dilated by ``2 half`` samples each way, then twice
    averaged over ``2 half + 1`` samples. ``mode`` continues ``v`` past its ends as
    :func:`numpy.pad` does: ``"wrap"`` (a closed track) or ``"edge"``."""
    out = _sliding(v, 2 * half, mode).max(axis=1)
    for _ in range(2):
        out = _sliding(out, half, mode).mean(axis=1)
    return out


def _sliding(v: np.ndarray, reach: int, mode: str) -> np.ndarray:
    """The windows ``v[i - reach : i + reach + 1]`` for every ``i``, shape ``(len(v), 2 reach +
    1)``, with ``v`` continued past its ends by ``mode``."""
    padded = np.pad(v, reach, mode=mode)  # type: ignore[call-overload]
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * reach + 1)


def mincurv(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    options: MincurvOptions | None = None,
    solver: ClarabelSettings | None = None,
    **keywords: Any,
) -> LineResult[MincurvDiagnostics]:
    """The minimum-curvature line: minimize the integral of the squared curvature over the
    arc length of the spline through the gate points, ``sum w_i kappa_i^2`` at the gates
    (see ``docs/methods/mincurv.md``).

    Parameters
    ----------
    track : Track
        The track; one unknown per gate (or per option ``step``), starting on the reference
        line.
    vehicle : Vehicle
        Its half width plus ``margin`` keeps the car's centre away from the edges.
    margin : float, optional
        Clearance between the car's side and the edge, default 0.25 m. [m]
    progress : callable, optional
        Called after each re-linearization with ``iteration``, ``lap_time`` [s],
        ``curvature_error`` [1/m], ``step_length`` [-], ``newton_iterations`` (Clarabel's
        interior-point iterations for that QP) and ``message``.
    options : MincurvOptions, optional
        ``iterations``, ``tol`` and ``step`` (see :class:`MincurvOptions`), default
        ``MincurvOptions()``.
    solver : ClarabelSettings, optional
        Clarabel's settings for each QP, default ``ClarabelSettings()`` (Python API only,
        not a command-line option).
    **keywords
        The fields of :class:`MincurvOptions`, set on top of ``options``
        (``mincurv(track, car, iterations=3)``).

    Returns
    -------
    LineResult
        ``status`` "converged" or "max_iterations" with the last line; "solver_failed" (the
        QP solver's status in ``message``) or "interrupted" (Ctrl-C) with the best line so far
        (lowest lap time; the reference line clipped into the bounds if no QP finished).
        ``history``: lap time after each re-linearization [s]. ``diagnostics``
        (:class:`~lapsim.optimize.diagnostics.MincurvDiagnostics`): ``curvature_error``
        [1/m], ``step_length`` [-] and ``max_move`` [m] per re-linearization,
        ``curvature_rms`` of the returned line [1/m], ``qp_time`` (set-up and solve of the
        QPs) [s], ``newton_iterations`` (Clarabel's iterations) in all, ``optimized_gates``.

    Examples
    --------
    >>> from lapsim.io.track_catalog import load_track
    >>> from lapsim.io.vehicle_files import load_vehicle
    >>> res = mincurv(load_track("Monza", step=3.0), load_vehicle("formula"))
    >>> res.status == "converged", res.lap_time < 90.0
    (True, True)
    """
    from lapsim.simulate.lap import simulate_lap

    started = time.perf_counter()
    opts = MincurvOptions.build(options, keywords)
    iterations, tol = opts.iterations, opts.tol
    solver = ClarabelSettings() if solver is None else solver
    if not isinstance(solver, ClarabelSettings):
        raise LapsimError(
            f"{track.name}: mincurv option solver must be a ClarabelSettings, got {solver!r}"
        )
    lo_all, hi_all = lambda_limits(track, vehicle, margin)
    idx = _gate_subset(track, opts.step)
    n = len(idx)
    lo, hi = lo_all[idx], hi_all[idx]
    left, gate = track.gate_left[idx], (track.gate_right - track.gate_left)[idx]
    width = np.hypot(gate[:, 0], gate[:, 1])
    gate_dir = gate / width[:, None]
    lam = np.clip(offset_to_lambda(track, np.zeros(len(track)))[idx], lo, hi)

    last_lam = best_lam = _expand(track, idx, lam, lo_all, hi_all)
    last_path = best_path = None
    best_time = np.inf
    history, errors, steps, moves = [], [], [], []
    qp_time, newton, done = 0.0, 0, 0
    status, message = LineStatus.MAX_ITERATIONS, ""
    state = spline_state(left + lam[:, None] * gate, track.closed)
    try:
        for it in range(1, iterations + 1):
            interrupt.check()  # a stop request ends here with the best line so far
            t0 = time.perf_counter()
            points = left + lam[:, None] * gate
            model = curvature_model(points, gate_dir, track.closed, state=state)
            sol = solve_curvature_qp(model, (lo - lam) * width, (hi - lam) * width, solver)
            qp_time += time.perf_counter() - t0
            newton += sol.iterations
            interrupt.check()
            if sol.z is None:  # not solved
                status = LineStatus.SOLVER_FAILED
                message = (
                    f"Clarabel QP solver: {sol.status} after {sol.iterations} "
                    f"iterations at re-linearization {it}"
                )
                break
            d_kappa = KAPPA_SCALE * (model.L @ sol.z - model.ell) - state.curvature
            residual = model.R @ model.z0 - model.rho
            slope = (
                2.0
                * model.w_ref
                * KAPPA_SCALE**2
                * float(residual @ (model.R @ (sol.z - model.z0)))
            )
            alpha, lam_new, new_state = _line_search(
                state, slope, lam, sol.z[:n] / width, lo, hi, left, gate, track.closed
            )
            kappa = new_state.curvature
            if alpha == 0.0:
                status = LineStatus.CONVERGED
                message = f"re-linearization {it}: no decrease along the QP step; stationary"
                break
            lam = lam_new
            error = float(np.max(np.abs(state.curvature + alpha * d_kappa - kappa)))
            state = new_state
            last_lam = _expand(track, idx, lam, lo_all, hi_all)
            last_path = track.line(last_lam)
            lap_time = float(simulate_lap(last_path, vehicle).lap_time)
            done = it
            history.append(lap_time)
            errors.append(error)
            steps.append(alpha)
            moves.append(float(alpha * np.max(np.abs(sol.z[:n]))))
            if lap_time < best_time:
                best_lam, best_path, best_time = last_lam, last_path, lap_time
            message = (
                f"re-linearization {it}: curvature error {error:.2e} 1/m (tol "
                f"{tol:.1e} 1/m), step {alpha:g}; QP {sol.status} in "
                f"{sol.iterations} Clarabel iterations"
            )
            if progress is not None:
                progress(
                    {
                        "iteration": it,
                        "lap_time": lap_time,
                        "curvature_error": error,
                        "step_length": alpha,
                        "newton_iterations": sol.iterations,
                        "message": message,
                    }
                )
            if error < tol and alpha == 1.0:
                status = LineStatus.CONVERGED
                break
    except KeyboardInterrupt:
        status = LineStatus.INTERRUPTED
        message = f"interrupted after {done} re-linearization(s); the best line so far"
    if status in (LineStatus.CONVERGED, LineStatus.MAX_ITERATIONS):
        result_lam, path = last_lam, last_path
    else:
        result_lam, path = best_lam, best_path
    path = track.line(result_lam) if path is None else path
    diagnostics = MincurvDiagnostics(
        curvature_error=tuple(errors),
        step_length=tuple(steps),
        max_move=tuple(moves),
        curvature_rms=float(np.sqrt(np.mean(path.curvature**2))),
        qp_time=qp_time,
        newton_iterations=newton,
        optimized_gates=n,
    )
    return make_result(
        track,
        vehicle,
        "mincurv",
        result_lam,
        status=status,
        message=message,
        iterations=done,
        started=started,
        history=history,
        diagnostics=diagnostics,
    )
