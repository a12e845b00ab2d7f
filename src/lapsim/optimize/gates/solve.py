"""``optimize_gates``: every start's descent, the local minima compared, the fastest returned."""

from __future__ import annotations

import hashlib
import math
import time
from typing import TYPE_CHECKING

import numpy as np

from lapsim.optimize.common import lambda_limits, make_result, offset_to_lambda
from lapsim.optimize.gates.options import STARTS, _check_options
from lapsim.optimize.gates.parallel import Progress, _Reporter, _run_starts, _Shared, _StopFlag
from lapsim.optimize.gates.starts import design_gates
from lapsim.optimize.result import SUCCESSFUL

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle


def _fingerprint(lam: np.ndarray) -> str:
    """A short hash of a line's lambdas rounded to 1e-3 (equal lines, equal fingerprints)."""
    return hashlib.sha1(np.round(lam, 3).tobytes()).hexdigest()[:10]


def _minima(track, runs, full, laps, tol) -> list[dict]:
    """Every start's minimum, fastest first; ``distinct`` marks the first of each group."""
    order = sorted(range(len(runs)), key=lambda i: laps[i])
    offsets = [lam * track.width for lam in full]
    best = offsets[order[0]] if order else None
    groups: list[int] = []
    out = []
    for i in order:
        same = next((g for g in groups if np.max(np.abs(offsets[i] - offsets[g])) <= tol), None)
        if same is None:
            groups.append(i)
        run = runs[i]
        out.append({
            "start": run.start,
            "lap_time_s": float(laps[i]),
            "start_lap_time_s": float(run.start_lap_time),
            "start_line_lap_time_s": float(run.start_line_lap_time),
            "iterations": int(run.iterations),
            "solve_time_s": float(run.solve_time),
            "model_lap_time_s": float(run.lap_time),
            "status": run.status,
            "message": run.message,
            "distinct": same is None,
            "same_as": None if same is None else runs[same].start,
            "max_offset_to_best_m": float(np.max(np.abs(offsets[i] - best))),
            "lam_fingerprint": _fingerprint(full[i]),
        })
    return out


def optimize_gates(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    gate_step: float | None = None,
    starts=STARTS,
    max_iter: int = 1000,
    tol: float = 1e-7,
    step_tol: float = 1e-4,
    max_time: float | None = None,
    direction: str = "lbfgs",
    distinct_tol: float = 0.5,
    smoothing: float | None = None,
    workers: int | None = None,
) -> LineResult:
    """Minimum-lap-time line with one lambda per design gate, multi-start descent.

    Parameters
    ----------
    track : Track
        The track; its gates carry the line.
    vehicle : Vehicle
        The car; the objective is its simulated lap time.
    margin : float, optional
        Clearance between the car's side and the edge, default 0.25 m. [m]
    progress : callable, optional
        Called after every iteration with ``iteration``, ``lap_time`` [s], ``start`` and
        ``message``, plus ``best_lap_time`` (of all starts so far) [s], ``starts_running``,
        ``starts_done`` and ``starts_total``. It is called from the worker threads (also
        with one worker), one call at a time. Raising KeyboardInterrupt in it stops the solve
        like Ctrl-C; any other exception stops every start and is raised.
    gate_step : float, optional
        Spacing of the design gates, default 10 m on a circuit and 2 m on an FS course. [m]
    starts : sequence of str or str
        Start lines, some of ``"centre"``, ``"inside"``, ``"outside"``, ``"mincurv"`` (a
        comma-separated string is accepted).
    max_iter : int
        Most iterations per start, >= 0.
    tol : float
        Converged when the relative lap-time gain stays <= tol for 5 iterations, or when no
        step gains and the smallest step would gain at most tol of the lap time even to
        first order, > 0. [-]
    step_tol : float
        The smallest step the line search tries: the largest move of a gate, > 0. [-]
    max_time : float, optional
        Wall-clock budget for all starts together; a start not begun by then is skipped. [s]
    direction : {"lbfgs", "gradient"}
        Search direction (see ``docs/methods/gates.md``).
    distinct_tol : float
        Lines closer than this everywhere are the same local minimum. [m]
    smoothing : float, optional
        Smoothing length of the descent metric (see ``docs/methods/gates.md``), >= 0;
        default two design-gate spacings. [m]
    workers : int, optional
        Threads running the starts, >= 1 (at most one per start is used); default
        ``min(len(starts), os.cpu_count())``. 1 runs them one after the other. The result
        does not depend on it (``max_time`` aside).

    Returns
    -------
    LineResult
        The fastest minimum. ``status``: "converged" (the relative gain stayed <= tol, or
        no step gains and the gradient is small), "stalled" (no step gains although the
        gradient promises a gain: the lap time jumps at a discrete switch of the simulation,
        the message says where), "max_iterations" (iteration limit or time limit),
        "interrupted" (Ctrl-C; the best line so far), "not_improved" (no start improved on
        its start line) or "solver_failed" (the car stalls on every start line).
        ``history``: lap time per iteration of the returned start [s]. ``extra``:
        ``local_minima`` (list of dicts: ``start``, ``lap_time_s``, ``start_lap_time_s`` (on
        the sampled spline), ``start_line_lap_time_s`` (the start on the track's line),
        ``iterations``, ``solve_time_s`` (wall clock of that start), ``status``, ``message``,
        ``distinct``, ``same_as``, ``max_offset_to_best_m``, ``lam_fingerprint``),
        ``start``, ``gate_step_m``,
        ``design_gates``, ``model_lap_time_s`` (the objective on the sampled spline) [s],
        ``total_iterations``, ``lap_evaluations``, ``gradient_evaluations``, ``workers``.

    Examples
    --------
    >>> from lapsim import load_track, load_vehicle
    >>> res = optimize_gates(load_track("fsg"), load_vehicle("fsae"), starts="centre")
    >>> res.lap_time < 23.6
    True
    """
    from lapsim.simulate.lap import packed

    started = time.perf_counter()
    opts = _check_options(track, gate_step, starts, max_iter, tol, step_tol, max_time, direction,
                          distinct_tol, smoothing, workers)
    lo_full, hi_full = lambda_limits(track, vehicle, margin)
    gates = design_gates(track, opts.gate_step)
    shared = _Shared(track, vehicle, packed(vehicle), gates, lo_full, hi_full, margin, opts,
                     None if opts.max_time is None else started + opts.max_time,
                     _StopFlag(), _Reporter(progress, len(opts.starts)))
    runs, interrupted = _run_starts(shared)
    runs = [r for r in runs if math.isfinite(r.lap_time)]
    if not runs:
        lam = np.clip(offset_to_lambda(track, np.zeros(len(track))), lo_full, hi_full)
        status = "interrupted" if interrupted else "solver_failed"
        return make_result(track, vehicle, "gates", lam, status=status,
                           message="no start line could be evaluated", iterations=0,
                           started=started, extra={"local_minima": []})
    full = [r.line_lam for r in runs]
    laps = [r.line_lap_time for r in runs]
    minima = _minima(track, runs, full, laps, opts.distinct_tol)
    b = int(np.argmin(laps))
    best = runs[b]
    status = "interrupted" if interrupted else best.status
    if status in SUCCESSFUL and best.line_lap_time >= best.history[0] and \
            best.line_iteration == 0:
        status = "not_improved"
    distinct = sum(m["distinct"] for m in minima)
    message = (f"best of {len(runs)} start(s): {best.start}, {distinct} distinct local "
               f"minim{'um' if distinct == 1 else 'a'}; {best.message}")
    extra = {
        "local_minima": minima,
        "start": best.start,
        "gate_step_m": float(opts.gate_step),
        "design_gates": int(len(gates)),
        "model_lap_time_s": float(best.lap_time),
        "returned_iteration": int(best.line_iteration),
        "total_iterations": int(sum(r.iterations for r in runs)),
        "lap_evaluations": int(sum(r.evaluations for r in runs)),
        "gradient_evaluations": int(sum(r.gradients for r in runs)),
        "workers": int(opts.workers),
    }
    return make_result(track, vehicle, "gates", full[b], status=status, message=message,
                       iterations=best.iterations, started=started, history=best.history,
                       extra=extra)
