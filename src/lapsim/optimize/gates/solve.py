"""``optimize_gates``: every start's descent, the local minima compared, the fastest returned."""

from __future__ import annotations

import hashlib
import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.optimize.common import lambda_limits, make_result, offset_to_lambda
from lapsim.optimize.diagnostics import GatesDiagnostics, LocalMinimum
from lapsim.optimize.gates.options import resolve
from lapsim.optimize.gates.parallel import Progress, _Reporter, _run_starts, _Shared, _StopFlag
from lapsim.optimize.gates.starts import design_gates
from lapsim.optimize.options import GatesOptions
from lapsim.optimize.result import SUCCESSFUL, LineStatus

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle


def _fingerprint(lam: np.ndarray) -> str:
    """A short hash of a line's lambdas rounded to 1e-3 (equal lines, equal fingerprints)."""
    return hashlib.sha1(np.round(lam, 3).tobytes()).hexdigest()[:10]


def _minima(track, runs, full, laps, tol) -> tuple[LocalMinimum, ...]:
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
        out.append(
            LocalMinimum(
                start=run.start,
                lap_time=float(laps[i]),
                start_lap_time=float(run.start_lap_time),
                start_line_lap_time=float(run.start_line_lap_time),
                iterations=int(run.iterations),
                solve_time=float(run.solve_time),
                model_lap_time=float(run.lap_time),
                stop=run.stop,
                distinct=same is None,
                same_as=None if same is None else runs[same].start,
                max_offset_to_best=float(np.max(np.abs(offsets[i] - best))),
                lam_fingerprint=_fingerprint(full[i]),
            )
        )
    return tuple(out)


def optimize_gates(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    options: GatesOptions | None = None,
    **keywords: Any,
) -> LineResult[GatesDiagnostics]:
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
    options : GatesOptions, optional
        ``gate_step``, ``starts``, ``max_iter``, ``tol``, ``step_tol``, ``max_time``,
        ``direction``, ``distinct_tol``, ``smoothing``, ``workers`` (see
        :class:`~lapsim.optimize.options.GatesOptions`), default ``GatesOptions()``.
    **keywords
        The fields of :class:`~lapsim.optimize.options.GatesOptions`, set on top of
        ``options`` (``optimize_gates(track, car, starts="centre", max_iter=50)``).

    Returns
    -------
    LineResult
        The fastest minimum. ``status``: "converged" (the relative gain stayed <= tol, or
        no step gains and the gradient is small), "stalled" (no step gains although the
        gradient promises a gain: the lap time jumps at a discrete switch of the simulation,
        the message says where), "max_iterations" (iteration limit or time limit),
        "interrupted" (Ctrl-C; the best line so far), "not_improved" (no start improved on
        its start line) or "solver_failed" (the car stalls on every start line).
        ``history``: lap time per iteration of the returned start [s]. ``diagnostics``
        (:class:`~lapsim.optimize.diagnostics.GatesDiagnostics`): ``local_minima`` (one
        :class:`~lapsim.optimize.diagnostics.LocalMinimum` a start, fastest first: ``start``,
        ``lap_time``, ``start_lap_time`` (on the sampled spline), ``start_line_lap_time``
        (the start on the track's line), ``iterations``, ``solve_time`` (wall clock of that
        start), ``stop`` (status, message, ``reason`` and the figures behind them),
        ``distinct``, ``same_as``, ``max_offset_to_best``, ``lam_fingerprint``), ``start``,
        ``gate_step``, ``design_gates``, ``model_lap_time`` (the objective on the sampled
        spline) [s], ``total_iterations``, ``lap_evaluations``, ``gradient_evaluations``,
        ``workers``.

    Examples
    --------
    >>> from lapsim import load_track, load_vehicle
    >>> res = optimize_gates(load_track("fsg"), load_vehicle("fsae"), starts="centre")
    >>> res.lap_time < 23.6
    True
    """
    from lapsim.simulate.lap import packed

    started = time.perf_counter()
    opts = resolve(track, GatesOptions.build(options, keywords))
    lo_full, hi_full = lambda_limits(track, vehicle, margin)
    gates = design_gates(track, opts.gate_step)
    shared = _Shared(
        track,
        vehicle,
        packed(vehicle),
        gates,
        lo_full,
        hi_full,
        margin,
        opts,
        None if opts.max_time is None else started + opts.max_time,
        _StopFlag(),
        _Reporter(progress, len(opts.starts)),
    )
    runs, interrupted = _run_starts(shared)
    runs = [r for r in runs if math.isfinite(r.lap_time)]
    if not runs:
        lam = np.clip(offset_to_lambda(track, np.zeros(len(track))), lo_full, hi_full)
        status = LineStatus.INTERRUPTED if interrupted else LineStatus.SOLVER_FAILED
        return make_result(
            track,
            vehicle,
            "gates",
            lam,
            status=status,
            message="no start line could be evaluated",
            iterations=0,
            started=started,
            diagnostics=GatesDiagnostics(local_minima=()),
        )
    full = [r.line_lam for r in runs]
    laps = [r.line_lap_time for r in runs]
    minima = _minima(track, runs, full, laps, opts.distinct_tol)
    b = int(np.argmin(laps))
    best = runs[b]
    status = LineStatus.INTERRUPTED if interrupted else best.stop.status
    if status in SUCCESSFUL and best.line_lap_time >= best.history[0] and best.line_iteration == 0:
        status = LineStatus.NOT_IMPROVED
    distinct = sum(m.distinct for m in minima)
    message = (
        f"best of {len(runs)} start(s): {best.start}, {distinct} distinct local "
        f"minim{'um' if distinct == 1 else 'a'}; {best.stop.message}"
    )
    diagnostics = GatesDiagnostics(
        local_minima=minima,
        start=best.start,
        gate_step=float(opts.gate_step),
        design_gates=int(len(gates)),
        model_lap_time=float(best.lap_time),
        returned_iteration=int(best.line_iteration),
        total_iterations=int(sum(r.iterations for r in runs)),
        lap_evaluations=int(sum(r.evaluations for r in runs)),
        gradient_evaluations=int(sum(r.gradients for r in runs)),
        workers=int(opts.workers),
    )
    return make_result(
        track,
        vehicle,
        "gates",
        full[b],
        status=status,
        message=message,
        iterations=best.iterations,
        started=started,
        history=best.history,
        diagnostics=diagnostics,
    )
