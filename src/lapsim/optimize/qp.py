"""Shortest-path and minimum-curvature racing lines as quadratic programs.

Both methods move one point per gate along the gate, ``p_i = left_i + lam_i (right_i - left_i)``,
keep ``lam`` inside :func:`~lapsim.optimize.common.lambda_limits` (the car's half width plus
the margin away from each edge) and return a :class:`~lapsim.optimize.result.LineResult`.

``shortest``
    Minimizes the sum of squared segment lengths ``sum |p_{i+1} - p_i|^2`` (closed tracks wrap
    around): exactly quadratic in ``lam`` with a (cyclic) tridiagonal Hessian, one QP, OSQP.

``mincurv``
    Minimizes ``sum w_i kappa_i^2``, the squared curvature of the line itself at the gates,
    each weighted by the length of line its gate stands for (``w_i``, half of the chord to
    either neighbour): the integral of ``kappa^2`` over the line's arc length by the
    trapezoidal rule. The curvature is that of the cubic spline through the gate points
    parameterized by chord length (periodic when closed, not-a-knot ends when open), the line
    :meth:`Track.line` builds. The spline's second
    derivatives ``M`` follow from the points through the tridiagonal system ``A(h) M = B(h) p``
    (``h`` the chord lengths); inverting ``A`` would make the QP dense, so ``M`` stays in it as
    unknowns tied to the points by that system, written ``M_i = a_i s_i nu_i + tau_i e_i`` with
    the parameter speed ``s = |p'|^2``, unit tangent ``e`` and normal ``nu`` of the current
    line. Each QP is the objective's residuals ``sqrt(w_i) kappa_i`` linearized at the current
    line (Gauss-Newton), including the first-order change of the chord lengths (in the spline
    system and in the weights) and of the heading and parameter speed ``p'``; its step is
    shortened until the actual ``sum w kappa^2`` decreases (Armijo), then the QP is set up
    again at the new line. The loop stops when the linearized curvature agrees with that of
    the spline through the new points to ``tol`` after a full step.

    The weights matter. The gates are spaced evenly along the reference line, not along the
    line: on the outside of a bend they fan out, on the inside they bunch up. The plain sum
    ``sum kappa_i^2`` counts each gate once, so a metre of line on the outside costs less
    curvature than a metre on the inside (by ``1 / (1 - kappa_ref n)`` at an offset ``n``
    from a reference line of curvature ``kappa_ref``), and its minimum drifts outwards,
    longer without being less curved. On modena_2019 (tum-research-car, 2 m gates) the plain
    sum's line was 2082 m long against the reference line's 1988 m, with a larger integral of
    ``kappa^2`` (0.702 1/m against 0.663 1/m for the weighted minimum), and 1.15 s slower than
    the centerline; the weighted line is 2029 m long and 1.19 s faster than the centerline
    (formula car 1.64 s, Subaru 2.37 s). The minimum on a ring is the outer edge either way.

    Freezing ``p'`` and ``h`` instead (a simpler linearization) is biased towards short lines:
    on a ring its fixed point is the inner edge, where the curvature is largest. TUM's
    published minimum-curvature race lines look like that frozen linearization (measured
    with the plain sum: on average 0.3 m from theirs on Silverstone, Monza and Sepang, with
    the formula car and no margin). This method's line is on average 0.62, 0.47 and 0.74 m
    from theirs (up to 12 m in places) and has a smaller integral of ``kappa^2`` than theirs
    on Silverstone and Sepang (0.326 against 0.328 1/m, 0.466 against 0.479 1/m) although
    theirs has more room.

    The objective penalizes the curvature of the line, not of the boundaries, so noisy widths
    (racetrack-database widths come from satellite images) only move the gates where the line
    touches an edge, and the line stays smooth. (A second-difference curvature instead of the
    spline's, a banded QP in ``u`` alone, leaves curvature spikes at the contact points in the
    spline through the points: 0.24 s slower on Silverstone with the formula car, measured with
    the frozen linearization.)

    The QP is solved by Clarabel, an interior-point solver with a sparse direct (LDL')
    factorization of its Newton systems: the equalities ``E z = r`` in its zero cone, the
    two sides of each gate's bound in its nonnegative cone. OSQP, a first-order method, needs
    thousands of iterations on it, because its reduced Hessian has a condition number growing
    like the fourth power of the number of gates (8000 ADMM iterations, 1.5 s, for one QP on
    Silverstone at a 3 m step); Clarabel needs 15 to 20 iterations of a few milliseconds.

References
----------
F. Braghin, F. Cheli, S. Melzi, E. Sabbioni, "Race driver model", Computers & Structures 86
(2008) 1503-1516 (shortest path and minimum curvature lines as QPs in gate positions).
A. Heilmeier et al., "Minimum curvature trajectory planning and control for an autonomous race
car", Vehicle System Dynamics 58 (2020) 1497-1527 (the linearized curvature QP, iterated).
C. de Boor, "A Practical Guide to Splines", Springer 1978, ch. IV (the cubic-spline system).
J. Nocedal, S. Wright, "Numerical Optimization", 2nd ed., Springer 2006, sec. 3.1 (Armijo),
10.3 (Gauss-Newton).
P. J. Goulart, Y. Chen, "Clarabel: An interior-point solver for conic programs with quadratic
objectives", arXiv:2405.12762 (2024).
B. Stellato et al., "OSQP: an operator splitting solver for quadratic programs", Mathematical
Programming Computation 12 (2020) 637-672.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import sparse
from scipy.interpolate import CubicSpline
from scipy.ndimage import maximum_filter1d, uniform_filter1d

from lapsim import interrupt
from lapsim.errors import LapsimError
from lapsim.optimize.common import lambda_limits, make_result, offset_to_lambda
from lapsim.track import geometry

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

__all__ = ["curvature_model", "mincurv", "shortest"]

Progress = Callable[[dict[str, Any]], None]

#: OSQP settings for ``shortest``: tolerances tight enough that the line sits on its bounds
#: to well under a millimetre. No polishing: it is not needed at these tolerances, and it
#: prints a line to stdout when no bound is active (OSQP 1.1), which a library must not do.
OSQP_SETTINGS = {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000,
                 "polishing": False}
KAPPA_SCALE = 0.01  # [1/m] the curvature unknowns of the QP are in units of this
DEFAULT_ITERATIONS = 10  # 2 to 5 on most circuits, up to 8 where the line moves far (see mincurv)
DEFAULT_TOL = 1e-3  # [1/m] largest |linearized - actual| curvature at the gates
#: Clarabel settings for ``mincurv``'s QPs: its default tolerances (1e-8, relative to the
#: problem's scale) already put a ring's line on its bound to well under a millimetre.
#: Iterative refinement of its Newton steps is off: the factorization alone solves them well
#: enough here (the line moves by under 2e-6 m, the spline system holds to 1e-10, Silverstone
#: at 3 m) and each QP takes 100 ms instead of 160 ms.
CLARABEL_SETTINGS = {"verbose": False, "max_iter": 100, "tol_gap_abs": 1e-8,
                     "tol_gap_rel": 1e-8, "tol_feas": 1e-8,
                     "iterative_refinement_enable": False}
LINE_SEARCH_HALVINGS = 8
MIN_GAP = 1e-6  # [m] bounds closer than this are opened to it (the move is clipped after)


# --- shortest path (OSQP) -----------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _OsqpSolution:
    x: np.ndarray | None  # None unless usable
    status: str  # OSQP's status text
    interrupted: bool
    iterations: int


def _solve_osqp(P, q, A, lower, upper, warm_x=None) -> _OsqpSolution:
    """Minimize ``0.5 x'Px + q'x`` subject to ``lower <= Ax <= upper`` with OSQP; "solved"
    and "solved inaccurate" (named in ``status``) give ``x``."""
    import osqp

    solver = osqp.OSQP()
    solver.setup(sparse.triu(P, format="csc"), q, sparse.csc_matrix(A), lower, upper,
                 **OSQP_SETTINGS)
    if warm_x is not None:
        solver.warm_start(x=warm_x)
    res = solver.solve(raise_error=False)
    code = res.info.status_val
    ok = code in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
    x = np.array(res.x, dtype=float) if ok and np.all(np.isfinite(res.x)) else None
    return _OsqpSolution(x, str(res.info.status), code == osqp.SolverStatus.OSQP_SIGINT,
                         int(res.info.iter))


def shortest(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
) -> LineResult:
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

    Returns
    -------
    LineResult
        ``status`` "converged", or "solver_failed" / "interrupted" with the reference line
        clipped into the bounds; OSQP's status text in ``message``;
        ``extra["line_length_gates_m"]``: length of the polygon through the gate points. [m]

    Examples
    --------
    >>> from lapsim.io.track_catalog import load_track
    >>> from lapsim.io.vehicle_files import load_vehicle
    >>> shortest(load_track("Monza"), load_vehicle("formula")).status
    'converged'
    """
    started = time.perf_counter()
    lo, hi = lambda_limits(track, vehicle, margin)
    n = len(track)
    m = n if track.closed else n - 1
    rows = np.arange(m)
    diff = sparse.csr_matrix(  # (diff v)_i = v_{i+1} - v_i
        (np.concatenate([-np.ones(m), np.ones(m)]),
         (np.concatenate([rows, rows]), np.concatenate([rows, (rows + 1) % n]))), shape=(m, n))
    left, gate = track.gate_left, track.gate_right - track.gate_left
    # segment vectors: diff @ left + diff @ diag(gate) @ lam, in x and in y
    mx, my = diff @ sparse.diags(gate[:, 0]), diff @ sparse.diags(gate[:, 1])
    scale = 2.0 / track.step**2  # about 1 per segment
    P = scale * (mx.T @ mx + my.T @ my)
    q = scale * (mx.T @ (diff @ left[:, 0]) + my.T @ (diff @ left[:, 1]))
    start = np.clip(offset_to_lambda(track, np.zeros(n)), lo, hi)
    sol = _solve_osqp(P, q, sparse.identity(n, format="csc"), lo, hi, warm_x=start)
    if sol.interrupted or interrupt.requested():
        status, lam = "interrupted", start
    elif sol.x is not None:
        status, lam = "converged", np.clip(sol.x, lo, hi)
    else:
        status, lam = "solver_failed", start
    message = f"OSQP: {sol.status} in {sol.iterations} ADMM iterations"
    length = geometry.polyline_length(track.gate_point(np.clip(lam, 0.0, 1.0)), track.closed)
    result = make_result(track, vehicle, "shortest", lam, status=status, message=message,
                         iterations=1, started=started, extra={"line_length_gates_m": length})
    if progress is not None:
        progress({"iteration": 1, "lap_time": result.lap_time, "message": message})
    return result


# --- the curvature of the spline through the gate points ----------------------------------------
def _spline_system(h: np.ndarray, closed: bool):
    """Sparse ``(A, B)``, shape (n, n), of the cubic-spline system ``A M = B p`` (``M`` the
    second derivatives at the knots) for chord lengths ``h`` (n closed, n - 1 open; periodic
    or not-a-knot); each row divided by the mean spacing at its knot. [-], [1/m^2]"""
    n = len(h) if closed else len(h) + 1
    idx = np.arange(n) if closed else np.arange(1, n - 1)
    h_prev, h_next = (h[(idx - 1) % n], h[idx]) if closed else (h[idx - 1], h[idx])
    norm = np.tile(2.0 / (h_prev + h_next), 3)
    rows = np.tile(idx, 3)
    cols = np.concatenate([(idx - 1) % n, idx, (idx + 1) % n])
    a = np.concatenate([h_prev / 6.0, (h_prev + h_next) / 3.0, h_next / 6.0]) * norm
    b = np.concatenate([1.0 / h_prev, -(1.0 / h_prev + 1.0 / h_next), 1.0 / h_next]) * norm
    if not closed:  # not-a-knot: continuous third derivative at the 2nd and last-but-one knot
        for row, k, h0, h1 in ((0, 0, h[0], h[1]), (n - 1, n - 3, h[-2], h[-1])):
            mean = 0.5 * (h0 + h1)
            rows, cols = np.append(rows, [row] * 3), np.append(cols, [k, k + 1, k + 2])
            a = np.append(a, [-h1 / mean, (h0 + h1) / mean, -h0 / mean])
            b = np.append(b, [0.0, 0.0, 0.0])
    return (sparse.csr_matrix((a, (rows, cols)), shape=(n, n)),
            sparse.csr_matrix((b, (rows, cols)), shape=(n, n)))


@dataclass(frozen=True, slots=True)
class _SplineState:
    """The spline through the gate points at its knots: chord lengths ``h`` [m], unit
    ``tangent`` (n, 2), ``speed2 = |p'|^2`` [-], second derivatives ``second`` (n, 2) [1/m],
    ``curvature`` [1/m] and the knots' arc-length ``weight`` (:func:`_knot_weights`) [m]."""

    h: np.ndarray
    tangent: np.ndarray
    speed2: np.ndarray
    second: np.ndarray
    curvature: np.ndarray
    weight: np.ndarray

    @property
    def objective(self) -> float:
        """``sum w_i kappa_i^2``, the line's integral of the squared curvature over its arc
        length by the trapezoidal rule at the knots. [1/m]"""
        return float(self.weight @ self.curvature**2)


def _spline_state(points: np.ndarray, closed: bool) -> _SplineState:
    spline = geometry.fit_spline(points, closed)
    t = spline.x[: len(points)]
    d1, d2 = spline(t, 1), spline(t, 2)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    h = np.diff(spline.x)
    return _SplineState(h, d1 / speed[:, None], speed**2, d2,
                        geometry.curvature_from_derivatives(d1, d2),
                        _chord_halves(len(points), closed) @ h)


def _chord_halves(n: int, closed: bool) -> sparse.csr_matrix:
    """``T``, shape (n, n closed or n - 1 open), giving each of ``n`` knots half of each
    chord next to it: ``w = T h`` (:func:`_knot_weights`). [-]"""
    j = np.arange(n if closed else n - 1)  # chord j joins knots j and j + 1
    return sparse.csr_matrix((np.full(2 * len(j), 0.5),
                              (np.concatenate([j, (j + 1) % n]), np.concatenate([j, j]))),
                             shape=(n, len(j)))


def _knot_weights(h: np.ndarray, closed: bool) -> np.ndarray:
    """Length of line each knot stands for, the weight of its squared curvature in the
    objective: half of each chord ``h`` next to it (the trapezoidal rule; the weights add up
    to the length of the polygon through the knots). [m]

    >>> _knot_weights(np.array([2.0, 4.0, 6.0]), closed=False)
    array([1., 3., 5., 3.])
    """
    n = len(h) if closed else len(h) + 1
    return _chord_halves(n, closed) @ np.asarray(h, dtype=float)


def _chord_change(points: np.ndarray, gate_dir: np.ndarray, closed: bool) -> sparse.csr_matrix:
    """``dh = D du``: first-order change of the chord lengths when each point moves by ``du``
    [m] along its unit gate direction. [-]"""
    n = len(points)
    j = np.arange(n if closed else n - 1)
    chord = points[(j + 1) % n] - points[j]
    chord /= np.hypot(chord[:, 0], chord[:, 1])[:, None]
    vals = np.concatenate([-np.sum(chord * gate_dir[j], axis=1),
                           np.sum(chord * gate_dir[(j + 1) % n], axis=1)])
    return sparse.csr_matrix((vals, (np.concatenate([j, j]), np.concatenate([j, (j + 1) % n]))),
                             shape=(len(j), n))


def _system_chord_derivative(state: _SplineState, points: np.ndarray, closed: bool):
    """Derivative of the row-normalized residual ``A(h) M - B(h) p`` with respect to each
    chord length at the current spline: sparse ``(R_x, R_y)``, each (n, len(h)). [1/m^2]"""
    h, M = state.h, state.second
    n, m = len(points), len(h)
    chord = np.roll(points, -1, axis=0) - points
    idx = np.arange(n) if closed else np.arange(1, n - 1)
    jp, jn = (idx - 1) % m, idx  # h_{i-1}, h_i
    norm = (2.0 / (h[jp] + h[jn]))[:, None]
    d_prev = M[(idx - 1) % n] / 6.0 + M[idx] / 3.0 - chord[(idx - 1) % n] / h[jp, None] ** 2
    d_next = M[idx] / 3.0 + M[(idx + 1) % n] / 6.0 + chord[idx] / h[jn, None] ** 2
    rows, cols = np.concatenate([idx, idx]), np.concatenate([jp, jn])
    vals = np.concatenate([d_prev * norm, d_next * norm])
    if not closed:  # not-a-knot rows: -h_b M_k + (h_a + h_b) M_{k+1} - h_a M_{k+2}, / mean
        for row, k, a, b in ((0, 0, 0, 1), (n - 1, n - 3, m - 2, m - 1)):
            mean = 0.5 * (h[a] + h[b])
            rows, cols = np.append(rows, [row, row]), np.append(cols, [a, b])
            vals = np.vstack([vals, (M[k + 1] - M[k + 2]) / mean, (M[k + 1] - M[k]) / mean])
    return tuple(sparse.csr_matrix((vals[:, c], (rows, cols)), shape=(n, m)) for c in (0, 1))


def _slope_change(state: _SplineState, points, gate_dir, dh, closed: bool):
    """First-order change of ``p'`` at the knots in terms of ``[du, dM_x, dM_y]`` (n each):
    sparse ``(S_x, S_y)``, each (n, 3n). ``p'_i = (p_{i+1} - p_i) / h_i - h_i (2 M_i +
    M_{i+1}) / 6``; at the last knot of an open spline ``(p_i - p_{i-1}) / h_{i-1} + h_{i-1}
    (M_{i-1} + 2 M_i) / 6``. [-], [m]"""
    n, h, M = len(points), state.h, state.second
    i = np.arange(n if closed else n - 1)
    j = (i + 1) % n
    seg = i if closed else np.append(i, n - 2)  # the chord each knot's p' uses
    out = []
    for c in (0, 1):
        mc = n * (1 + c)  # first column of M_c
        rows, cols = np.tile(i, 4), np.concatenate([j, i, mc + i, mc + j])
        vals = np.concatenate([gate_dir[j, c] / h[i], -gate_dir[i, c] / h[i], -h[i] / 3.0,
                               -h[i] / 6.0])
        dpdh = -(points[j, c] - points[i, c]) / h[i] ** 2 - (2 * M[i, c] + M[j, c]) / 6.0
        if not closed:
            k, hk = n - 1, h[n - 2]
            rows = np.append(rows, [k] * 4)
            cols = np.append(cols, [k, k - 1, mc + k - 1, mc + k])
            vals = np.append(vals, [gate_dir[k, c] / hk, -gate_dir[k - 1, c] / hk, hk / 6.0,
                                    hk / 3.0])
            dpdh = np.append(dpdh, -(points[k, c] - points[k - 1, c]) / hk**2
                             + (M[k - 1, c] + 2 * M[k, c]) / 6.0)
        S = sparse.csr_matrix((vals, (rows, cols)), shape=(n, 3 * n))
        pick = sparse.csr_matrix((dpdh, (np.arange(n), seg)), shape=(n, dh.shape[0]))
        out.append(S + sparse.hstack([pick @ dh, sparse.csr_matrix((n, 2 * n))]))
    return tuple(out)


@dataclass(frozen=True, slots=True)
class CurvatureModel:
    """The curvature at the knots of the spline through the gate points, linearized.

    Unknowns ``z = [u, a / KAPPA_SCALE, tau]`` (n each): ``u`` moves each point along its gate
    [m]; the second derivative at each knot is ``M = a s nu + tau e`` with ``s``, ``nu``,
    ``e`` of the current line. ``E z = r`` is the spline system ``A(h) M = B(h) p`` to first
    order (the changing chord lengths included); ``kappa / KAPPA_SCALE = L z - ell`` is the
    curvature to first order (the changing ``p'`` included); ``z0`` is the current line.

    The objective's residuals ``sqrt(w / w_ref) kappa / KAPPA_SCALE = R z - rho`` to first
    order, the knot weights ``w`` (:func:`_knot_weights`) changing with the chord lengths
    too; ``w_ref`` [m] is their mean on the current line, a constant that keeps the
    residuals near ``kappa / KAPPA_SCALE``. So ``sum w kappa^2 = w_ref KAPPA_SCALE^2
    |R z - rho|^2`` to second order.
    """

    E: sparse.csr_matrix
    r: np.ndarray
    L: sparse.csr_matrix
    ell: np.ndarray
    z0: np.ndarray
    R: sparse.csr_matrix
    rho: np.ndarray
    w_ref: float


def curvature_model(points: np.ndarray, gate_dir: np.ndarray, closed: bool) -> CurvatureModel:
    """Linearize the curvature of the chord-length spline through ``points`` (n, 2) [m] for
    moves along the unit gate directions ``gate_dir`` (n, 2); see :class:`CurvatureModel`.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    >>> ring = 20.0 * np.column_stack([np.cos(t), np.sin(t)])
    >>> m = curvature_model(ring, -ring / 20.0, closed=True)   # gates point inwards
    >>> round(float(KAPPA_SCALE * np.mean(m.L @ m.z0 - m.ell)), 4)
    0.05
    """
    return _curvature_model(_spline_state(points, closed), points, gate_dir, closed)


def _curvature_model(state: _SplineState, points, gate_dir, closed: bool) -> CurvatureModel:
    n = len(points)
    A, B = _spline_system(state.h, closed)
    e = state.tangent
    nu = np.column_stack([-e[:, 1], e[:, 0]])
    dh = _chord_change(points, gate_dir, closed)
    dres = _system_chord_derivative(state, points, closed)
    zeros = sparse.csr_matrix((n, n))
    to_m = [sparse.hstack([sparse.diags(KAPPA_SCALE * state.speed2 * nu[:, c]),
                           sparse.diags(e[:, c])]) for c in (0, 1)]  # [a, tau] -> M_c
    E = sparse.vstack([
        sparse.hstack([dres[c] @ dh - B @ sparse.diags(gate_dir[:, c]), A @ to_m[c]])
        for c in (0, 1)
    ], format="csr")
    r = np.concatenate([B @ points[:, 0], B @ points[:, 1]])
    # kappa = cross(p', M) / |p'|^3:  d kappa = da + dp' . g,
    # g = (M_y, -M_x) / |p'|^3 - 3 kappa e / |p'|
    speed = np.sqrt(state.speed2)
    M, kappa = state.second, state.curvature
    g = (np.column_stack([M[:, 1], -M[:, 0]]) / speed[:, None] ** 3
         - 3.0 * (kappa / speed)[:, None] * e)
    S = _slope_change(state, points, gate_dir, dh, closed)
    z_to_m = sparse.block_diag([sparse.identity(n), sparse.vstack(to_m)])  # -> [u, M_x, M_y]
    J = (sparse.diags(g[:, 0]) @ S[0] + sparse.diags(g[:, 1]) @ S[1]) @ z_to_m
    L = sparse.csr_matrix(J / KAPPA_SCALE + sparse.hstack([zeros, sparse.identity(n), zeros]))
    z0 = np.concatenate([np.zeros(n), kappa / KAPPA_SCALE, np.sum(M * e, axis=1)])
    ell = L @ z0 - kappa / KAPPA_SCALE
    # sqrt(w / w_ref) kappa: d = sqrt(w / w_ref) d kappa + kappa / (2 sqrt(w w_ref)) dw,
    # dw = T dh = T D du
    w = state.weight
    w_ref = float(np.mean(w))
    root = np.sqrt(w / w_ref)
    dw = _chord_halves(n, closed) @ dh
    R = sparse.csr_matrix(
        sparse.diags(root) @ L
        + sparse.hstack([sparse.diags(kappa / KAPPA_SCALE / (2.0 * np.sqrt(w * w_ref))) @ dw,
                         sparse.csr_matrix((n, 2 * n))]))
    return CurvatureModel(E, r, L, ell, z0, R, root * ell, w_ref)


# --- the QP solver (Clarabel) -------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _QpSolution:
    """A Clarabel solve: ``z`` and the bound multipliers ``y_lo``, ``y_hi`` (None unless
    "Solved" or "AlmostSolved"), Clarabel's ``status`` text and its ``iterations``."""

    z: np.ndarray | None
    y_lo: np.ndarray | None
    y_hi: np.ndarray | None
    status: str
    iterations: int

    @property
    def solved(self) -> bool:
        return self.z is not None


def _solve_bounded_qp(P, q, E, r, lo, hi, settings: dict[str, Any] | None = None) -> _QpSolution:
    """Minimize ``0.5 z'Pz + q'z`` subject to ``E z = r`` and ``lo <= z[:nb] <= hi`` with
    Clarabel (``settings`` default :data:`CLARABEL_SETTINGS`).

    In Clarabel's form ``A z + s = b``: the rows of ``E`` with ``s`` in the zero cone, then
    ``z[:nb] + s = hi`` and ``-z[:nb] + s = -lo`` with ``s >= 0``. Its dual ``y`` of those
    rows satisfies ``P z + q + A'y = 0``; ``y_hi``, ``y_lo`` are the bound parts of it.
    """
    import clarabel

    k, nb, m = len(q), len(lo), E.shape[0]
    bound = sparse.eye(nb, k, format="csr")
    A = sparse.vstack([sparse.csr_matrix(E), bound, -bound], format="csc")
    b = np.concatenate([r, hi, -lo])
    opts = clarabel.DefaultSettings()
    for key, value in (CLARABEL_SETTINGS if settings is None else settings).items():
        setattr(opts, key, value)
    cones = [clarabel.ZeroConeT(m), clarabel.NonnegativeConeT(2 * nb)]
    solver = clarabel.DefaultSolver(sparse.triu(P, format="csc"), np.asarray(q, dtype=float),
                                    A, b, cones, opts)
    sol = solver.solve()
    status = str(sol.status)
    x, y = np.array(sol.x, dtype=float), np.array(sol.z, dtype=float)
    if status not in ("Solved", "AlmostSolved") or not np.all(np.isfinite(x)):
        return _QpSolution(None, None, None, status, int(sol.iterations))
    return _QpSolution(x, y[m + nb:], y[m:m + nb], status, int(sol.iterations))


def _solve_curvature_qp(model: CurvatureModel, u_lo, u_hi) -> _QpSolution:
    """``min |R z - rho|^2`` (the linearized ``sum w kappa^2``) subject to ``E z = r`` and
    ``u_lo <= u <= u_hi`` [m]."""
    shut = u_hi - u_lo < MIN_GAP
    u_lo, u_hi = np.where(shut, u_lo - MIN_GAP, u_lo), np.where(shut, u_hi + MIN_GAP, u_hi)
    P = 2.0 * (model.R.T @ model.R)
    q = -2.0 * (model.R.T @ model.rho)
    return _solve_bounded_qp(P, q, model.E, model.r, u_lo, u_hi)


# --- minimum curvature --------------------------------------------------------------------------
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
        new = _spline_state(left + trial[:, None] * gate, closed)
        if new.objective <= j0 + 1e-4 * alpha * slope:
            return alpha, trial, new
        alpha *= 0.5
    return 0.0, lam, state


def _gate_subset(track: Track, step) -> np.ndarray:
    """Indices of the gates to optimize on: all, or about one per ``step`` [m]."""
    n = len(track)
    if step is None:
        return np.arange(n)
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise LapsimError(f"{track.name}: mincurv option step must be a number of metres, "
                          f"got {step!r}") from None
    if not (np.isfinite(step) and step > 0):
        raise LapsimError(f"{track.name}: mincurv option step must be > 0 m, got {step}")
    k = max(1, int(round(step * (n if track.closed else n - 1) / track.length)))
    if track.closed:
        m = max(8, int(round(n / k)))
        return np.unique(np.round(np.linspace(0, n, m, endpoint=False)).astype(int))
    return np.unique(np.round(np.linspace(0, n - 1, max(4, int(round((n - 1) / k)) + 1)))
                     .astype(int))


def _expand(track: Track, idx: np.ndarray, lam_sub: np.ndarray, lo, hi) -> np.ndarray:
    """Lambda at every gate of the spline through the points at the gates ``idx`` (where it
    crosses each gate), pushed back inside ``[lo, hi]`` by a smooth shift where it bulges out
    between them (a plain clip would leave kinks, seconds slower in the lap simulation)."""
    if len(idx) == len(track):
        return np.clip(lam_sub, lo, hi)
    s = track.distance
    f = (CubicSpline(np.append(s[idx], track.length), np.append(lam_sub, lam_sub[0]),
                     bc_type="periodic") if track.closed else CubicSpline(s[idx], lam_sub))
    gate = track.gate_right - track.gate_left
    width = np.hypot(gate[:, 0], gate[:, 1])
    sub = track.gate_left[idx] + lam_sub[:, None] * gate[idx]
    dense = geometry.resample_points(sub, track.closed, 0.25 * track.step).points
    hit = geometry.distance_along_rays(track.gate_left, gate / width[:, None], dense,
                                       track.closed)
    lam = np.where(np.isfinite(hit), hit / width, f(s))  # f: where no crossing is found
    half = int(np.ceil(len(track) / len(idx)))  # gates from one optimized gate to the next
    mode = "wrap" if track.closed else "nearest"
    for _ in range(4):
        over, under = np.maximum(lam - hi, 0.0), np.maximum(lo - lam, 0.0)
        if not (np.any(over > 0) or np.any(under > 0)):
            break
        lam = lam - _smooth_cover(over, half, mode) + _smooth_cover(under, half, mode)
    return np.clip(lam, lo, hi)


def _smooth_cover(v: np.ndarray, half: int, mode: str) -> np.ndarray:
    """A smooth function >= ``v``: ``v`` dilated by ``2 half`` samples each way, then twice
    averaged over ``2 half + 1`` samples."""
    out = maximum_filter1d(v, 4 * half + 1, mode=mode)
    for _ in range(2):
        out = uniform_filter1d(out, 2 * half + 1, mode=mode)
    return out


def _check_options(track: Track, iterations, tol) -> tuple[int, float]:
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
            or iterations < 1:
        raise LapsimError(f"{track.name}: mincurv option iterations must be an integer >= 1, "
                          f"got {iterations!r}")
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise LapsimError(f"{track.name}: mincurv option tol must be a number in 1/m, "
                          f"got {tol!r}") from None
    if not (np.isfinite(tol) and tol > 0):
        raise LapsimError(f"{track.name}: mincurv option tol must be > 0 1/m, got {tol}")
    return int(iterations), tol


def mincurv(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    iterations: int = DEFAULT_ITERATIONS,
    tol: float = DEFAULT_TOL,
    step: float | None = None,
) -> LineResult:
    """The minimum-curvature line: minimize the integral of the squared curvature over the
    arc length of the spline through the gate points, ``sum w_i kappa_i^2`` at the gates
    (see the module docstring).

    Parameters
    ----------
    track : Track
        The track; one unknown per gate (or per ``step``), starting on the reference line.
    vehicle : Vehicle
        Its half width plus ``margin`` keeps the car's centre away from the edges.
    margin : float, optional
        Clearance between the car's side and the edge, default 0.25 m. [m]
    progress : callable, optional
        Called after each re-linearization with ``iteration``, ``lap_time`` [s],
        ``curvature_error`` [1/m], ``step_length`` [-], ``newton_iterations`` (Clarabel's
        interior-point iterations for that QP) and ``message``.
    iterations : int
        Most re-linearizations (QP solves), >= 1. Two to five are enough on most bundled
        circuits at the default ``tol``; where the line moves by metres for several iterations
        before it settles (Norisring 8, Austin and Shanghai up to 7) the default allows for it.
    tol : float
        Converged when, after a full step, the largest difference between the linearized
        curvature and that of the spline through the new points is below this, > 0. [1/m]
    step : float, optional
        Optimize on about one gate per ``step`` (coarser than the track's step: a smaller QP);
        the line is the spline through those points, cut with every gate and pushed smoothly
        inside the bounds where it bulges out between them. Default: every gate. [m]

    Returns
    -------
    LineResult
        ``status`` "converged" or "max_iterations" with the last line; "solver_failed" (the
        QP solver's status in ``message``) or "interrupted" (Ctrl-C) with the best line so far
        (lowest lap time; the reference line clipped into the bounds if no QP finished).
        ``history``: lap time after each re-linearization [s]. ``extra``:
        ``curvature_error`` [1/m], ``step_length`` [-] and ``max_move_m`` [m] per
        re-linearization, ``curvature_rms_1pm`` of the returned line [1/m], ``qp_time_s``
        (set-up and solve of the QPs) [s], ``newton_iterations`` (Clarabel's iterations) in
        all, ``optimized_gates``.

    Examples
    --------
    >>> from lapsim.io.track_catalog import load_track
    >>> from lapsim.io.vehicle_files import load_vehicle
    >>> res = mincurv(load_track("Monza", step=3.0), load_vehicle("formula"))
    >>> res.status, res.lap_time < 90.0
    ('converged', True)
    """
    from lapsim.simulate.lap import simulate_lap

    started = time.perf_counter()
    iterations, tol = _check_options(track, iterations, tol)
    lo_all, hi_all = lambda_limits(track, vehicle, margin)
    idx = _gate_subset(track, step)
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
    status, message = "max_iterations", ""
    state = _spline_state(left + lam[:, None] * gate, track.closed)
    try:
        for it in range(1, iterations + 1):
            interrupt.check()  # a stop request ends here with the best line so far
            t0 = time.perf_counter()
            points = left + lam[:, None] * gate
            model = _curvature_model(state, points, gate_dir, track.closed)
            sol = _solve_curvature_qp(model, (lo - lam) * width, (hi - lam) * width)
            qp_time += time.perf_counter() - t0
            newton += sol.iterations
            interrupt.check()
            if sol.z is None:  # not solved
                status = "solver_failed"
                message = (f"Clarabel QP solver: {sol.status} after {sol.iterations} "
                           f"iterations at re-linearization {it}")
                break
            d_kappa = KAPPA_SCALE * (model.L @ sol.z - model.ell) - state.curvature
            residual = model.R @ model.z0 - model.rho
            slope = (2.0 * model.w_ref * KAPPA_SCALE**2
                     * float(residual @ (model.R @ (sol.z - model.z0))))
            alpha, lam_new, new_state = _line_search(state, slope, lam, sol.z[:n] / width,
                                                     lo, hi, left, gate, track.closed)
            kappa = new_state.curvature
            if alpha == 0.0:
                status = "converged"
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
            message = (f"re-linearization {it}: curvature error {error:.2e} 1/m (tol "
                       f"{tol:.1e} 1/m), step {alpha:g}; QP {sol.status} in "
                       f"{sol.iterations} Clarabel iterations")
            if progress is not None:
                progress({"iteration": it, "lap_time": lap_time, "curvature_error": error,
                          "step_length": alpha, "newton_iterations": sol.iterations,
                          "message": message})
            if error < tol and alpha == 1.0:
                status = "converged"
                break
    except KeyboardInterrupt:
        status = "interrupted"
        message = f"interrupted after {done} re-linearization(s); the best line so far"
    if status in ("converged", "max_iterations"):
        result_lam, path = last_lam, last_path
    else:
        result_lam, path = best_lam, best_path
    path = track.line(result_lam) if path is None else path
    extra = {
        "curvature_error": errors,
        "step_length": steps,
        "max_move_m": moves,
        "curvature_rms_1pm": float(np.sqrt(np.mean(path.curvature**2))),
        "qp_time_s": qp_time,
        "newton_iterations": newton,
        "optimized_gates": n,
    }
    return make_result(track, vehicle, "mincurv", result_lam, status=status, message=message,
                       iterations=done, started=started, history=history, extra=extra)
