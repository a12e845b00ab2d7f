"""``shortest``: the shortest path through the gates, one QP solved with OSQP.

The line moves one point per gate along the gate; the objective, the sum of squared segment
lengths, is exactly quadratic in the gate positions. The model and references:
``docs/methods/shortest.md``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import sparse

from lapsim import interrupt
from lapsim.errors import LapsimError
from lapsim.optimize.common import lambda_limits, make_result, offset_to_lambda
from lapsim.optimize.diagnostics import ShortestDiagnostics
from lapsim.optimize.options import ShortestOptions
from lapsim.optimize.result import LineStatus
from lapsim.track import geometry

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

__all__ = ["OsqpSettings", "shortest"]

Progress = Callable[[dict[str, Any]], None]


@dataclass(frozen=True, slots=True, kw_only=True)
class OsqpSettings:
    """OSQP's settings for ``shortest`` (the names are OSQP's own).

    The default tolerances put the line on its bounds to well under a millimetre. Polishing
    is off: it is not needed at these tolerances, and it prints a line to stdout when no bound
    is active (OSQP 1.1), which a library must not do. ``verbose`` prints OSQP's log.

    Examples
    --------
    >>> OsqpSettings(max_iter=1).eps_abs
    1e-07
    """

    verbose: bool = False
    eps_abs: float = 1e-7
    eps_rel: float = 1e-7
    max_iter: int = 20000
    polishing: bool = False


@dataclass(frozen=True, slots=True)
class _OsqpSolution:
    x: np.ndarray | None  # None unless usable
    status: str  # OSQP's status text
    interrupted: bool
    iterations: int


def _solve_osqp(P, q, A, lower, upper, settings: OsqpSettings, warm_x=None) -> _OsqpSolution:
    """Minimize ``0.5 x'Px + q'x`` subject to ``lower <= Ax <= upper`` with OSQP; "solved"
    and "solved inaccurate" (named in ``status``) give ``x``."""
    import osqp

    solver = osqp.OSQP()
    solver.setup(
        sparse.triu(P, format="csc"), q, sparse.csc_matrix(A), lower, upper, **asdict(settings)
    )
    if warm_x is not None:
        solver.warm_start(x=warm_x)
    res = solver.solve(raise_error=False)
    code = res.info.status_val
    ok = code in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
    x = np.array(res.x, dtype=float) if ok and np.all(np.isfinite(res.x)) else None
    return _OsqpSolution(
        x, str(res.info.status), code == osqp.SolverStatus.OSQP_SIGINT, int(res.info.iter)
    )


def shortest(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    options: ShortestOptions | None = None,
    solver: OsqpSettings | None = None,
    **keywords: Any,
) -> LineResult[ShortestDiagnostics]:
    """The shortest path through the gates: minimize the sum of squared segment lengths.

    Parameters
    ----------
    track : Track
        The track; one unknown (lambda) per gate.
    vehicle : Vehicle
        Its half width plus ``margin`` keeps the car's centre away from the edges.
    margin : float, optional
        Clearance between the car's side and the edge, default 0.25 m. [m]
    progress : callable, optional
        Called once, after the solve, with ``iteration``, ``lap_time`` [s] and ``message``.
    options : ShortestOptions, optional
        ``shortest`` takes no options; a keyword option is an error.
    solver : OsqpSettings, optional
        OSQP's settings, default ``OsqpSettings()`` (Python API only, not a command-line
        option).

    Returns
    -------
    LineResult
        ``status`` "converged", or "solver_failed" / "interrupted" with the reference line
        clipped into the bounds; OSQP's status text in ``message``;
        ``diagnostics.line_length_gates``: length of the polygon through the gate points. [m]

    Examples
    --------
    >>> from lapsim.io.track_catalog import load_track
    >>> from lapsim.io.vehicle_files import load_vehicle
    >>> print(shortest(load_track("Monza"), load_vehicle("formula")).status)
    converged
    """
    started = time.perf_counter()
    ShortestOptions.build(options, keywords)
    solver = OsqpSettings() if solver is None else solver
    if not isinstance(solver, OsqpSettings):
        raise LapsimError(
            f"{track.name}: shortest option solver must be an OsqpSettings, got {solver!r}"
        )
    lo, hi = lambda_limits(track, vehicle, margin)
    n = len(track)
    m = n if track.closed else n - 1
    rows = np.arange(m)
    diff = sparse.csr_matrix(  # (diff v)_i = v_{i+1} - v_i
        (
            np.concatenate([-np.ones(m), np.ones(m)]),
            (np.concatenate([rows, rows]), np.concatenate([rows, (rows + 1) % n])),
        ),
        shape=(m, n),
    )
    left, gate = track.gate_left, track.gate_right - track.gate_left
    # segment vectors: diff @ left + diff @ diag(gate) @ lam, in x and in y
    mx, my = diff @ sparse.diags(gate[:, 0]), diff @ sparse.diags(gate[:, 1])
    scale = 2.0 / track.step**2  # about 1 per segment
    P = scale * (mx.T @ mx + my.T @ my)
    q = scale * (mx.T @ (diff @ left[:, 0]) + my.T @ (diff @ left[:, 1]))
    start = np.clip(offset_to_lambda(track, np.zeros(n)), lo, hi)
    sol = _solve_osqp(P, q, sparse.identity(n, format="csc"), lo, hi, solver, warm_x=start)
    if sol.interrupted or interrupt.requested():
        status, lam = LineStatus.INTERRUPTED, start
    elif sol.x is not None:
        status, lam = LineStatus.CONVERGED, np.clip(sol.x, lo, hi)
    else:
        status, lam = LineStatus.SOLVER_FAILED, start
    message = f"OSQP: {sol.status} in {sol.iterations} ADMM iterations"
    length = geometry.polyline_length(track.gate_point(np.clip(lam, 0.0, 1.0)), track.closed)
    result = make_result(
        track,
        vehicle,
        "shortest",
        lam,
        status=status,
        message=message,
        iterations=1,
        started=started,
        diagnostics=ShortestDiagnostics(line_length_gates=length),
    )
    if progress is not None:
        progress({"iteration": 1, "lap_time": result.lap_time, "message": message})
    return result
