"""The curvature QP that ``mincurv`` solves at each re-linearization.

The cubic spline through the gate points (its system ``A(h) M = B(h) p`` and its state at the
knots), the curvature at the knots linearized for moves along the gates
(:func:`curvature_model`), and the bounded QP over it, solved with Clarabel
(:func:`solve_curvature_qp`). The model, its equations and references:
``docs/methods/mincurv.md``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import sparse

from lapsim.track import geometry

__all__ = [
    "ClarabelSettings",
    "CurvatureModel",
    "QpSolution",
    "SplineState",
    "curvature_model",
    "knot_weights",
    "solve_bounded_qp",
    "solve_curvature_qp",
    "spline_state",
]

KAPPA_SCALE = 0.01  # [1/m] the curvature unknowns of the QP are in units of this
MIN_GAP = 1e-6  # [m] bounds closer than this are opened to it (the move is clipped after)


@dataclass(frozen=True, slots=True, kw_only=True)
class ClarabelSettings:
    """Clarabel's settings for the curvature QPs (the names are Clarabel's own).

    The defaults: Clarabel's own tolerances (1e-8, relative to the problem's scale) put a
    ring's line on its bound to well under a millimetre; iterative refinement of the Newton
    steps is off, since the factorization alone solves them well enough here and each QP is
    faster (figures in ``docs/methods/mincurv.md``). ``verbose`` prints Clarabel's log to
    stdout.

    Examples
    --------
    >>> ClarabelSettings(max_iter=1).max_iter
    1
    """

    verbose: bool = False
    max_iter: int = 100
    tol_gap_abs: float = 1e-8
    tol_gap_rel: float = 1e-8
    tol_feas: float = 1e-8
    iterative_refinement_enable: bool = False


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
    return (
        sparse.csr_matrix((a, (rows, cols)), shape=(n, n)),
        sparse.csr_matrix((b, (rows, cols)), shape=(n, n)),
    )


@dataclass(frozen=True, slots=True)
class SplineState:
    """The spline through the gate points at its knots: chord lengths ``h`` [m], unit
    ``tangent`` (n, 2), ``speed2 = |p'|^2`` [-], second derivatives ``second`` (n, 2) [1/m],
    ``curvature`` [1/m] and the knots' arc-length ``weight`` (:func:`knot_weights`) [m]."""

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


def spline_state(points: np.ndarray, closed: bool) -> SplineState:
    """The :class:`SplineState` of the chord-length spline through ``points`` (n, 2) [m]
    (periodic when ``closed``, not-a-knot ends otherwise)."""
    spline = geometry.fit_spline(points, closed)
    t = spline.x[: len(points)]
    d1, d2 = spline(t, 1), spline(t, 2)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    h = np.diff(spline.x)
    return SplineState(
        h,
        d1 / speed[:, None],
        speed**2,
        d2,
        geometry.curvature_from_derivatives(d1, d2),
        _chord_halves(len(points), closed) @ h,
    )


def _chord_halves(n: int, closed: bool) -> sparse.csr_matrix:
    """``T``, shape (n, n closed or n - 1 open), giving each of ``n`` knots half of each
    chord next to it: ``w = T h`` (:func:`knot_weights`). [-]"""
    j = np.arange(n if closed else n - 1)  # chord j joins knots j and j + 1
    return sparse.csr_matrix(
        (np.full(2 * len(j), 0.5), (np.concatenate([j, (j + 1) % n]), np.concatenate([j, j]))),
        shape=(n, len(j)),
    )


def knot_weights(h: np.ndarray, closed: bool) -> np.ndarray:
    """Length of line each knot stands for, the weight of its squared curvature in the
    objective: half of each chord ``h`` next to it (the trapezoidal rule; the weights add up
    to the length of the polygon through the knots). [m]

    >>> knot_weights(np.array([2.0, 4.0, 6.0]), closed=False)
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
    vals = np.concatenate(
        [-np.sum(chord * gate_dir[j], axis=1), np.sum(chord * gate_dir[(j + 1) % n], axis=1)]
    )
    return sparse.csr_matrix(
        (vals, (np.concatenate([j, j]), np.concatenate([j, (j + 1) % n]))), shape=(len(j), n)
    )


def _system_chord_derivative(state: SplineState, points: np.ndarray, closed: bool):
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


def _slope_change(state: SplineState, points, gate_dir, dh, closed: bool):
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
        vals = np.concatenate(
            [gate_dir[j, c] / h[i], -gate_dir[i, c] / h[i], -h[i] / 3.0, -h[i] / 6.0]
        )
        dpdh = -(points[j, c] - points[i, c]) / h[i] ** 2 - (2 * M[i, c] + M[j, c]) / 6.0
        if not closed:
            k, hk = n - 1, h[n - 2]
            rows = np.append(rows, [k] * 4)
            cols = np.append(cols, [k, k - 1, mc + k - 1, mc + k])
            vals = np.append(
                vals, [gate_dir[k, c] / hk, -gate_dir[k - 1, c] / hk, hk / 6.0, hk / 3.0]
            )
            dpdh = np.append(
                dpdh, -(points[k, c] - points[k - 1, c]) / hk**2 + (M[k - 1, c] + 2 * M[k, c]) / 6.0
            )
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
    order, the knot weights ``w`` (:func:`knot_weights`) changing with the chord lengths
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


def curvature_model(
    points: np.ndarray, gate_dir: np.ndarray, closed: bool, *, state: SplineState | None = None
) -> CurvatureModel:
    """Linearize the curvature of the chord-length spline through ``points`` (n, 2) [m] for
    moves along the unit gate directions ``gate_dir`` (n, 2); see :class:`CurvatureModel`.
    ``state``: :func:`spline_state` of ``points`` if the caller has it already.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    >>> ring = 20.0 * np.column_stack([np.cos(t), np.sin(t)])
    >>> m = curvature_model(ring, -ring / 20.0, closed=True)   # gates point inwards
    >>> round(float(KAPPA_SCALE * np.mean(m.L @ m.z0 - m.ell)), 4)
    0.05
    """
    if state is None:
        state = spline_state(points, closed)
    n = len(points)
    A, B = _spline_system(state.h, closed)
    e = state.tangent
    nu = np.column_stack([-e[:, 1], e[:, 0]])
    dh = _chord_change(points, gate_dir, closed)
    dres = _system_chord_derivative(state, points, closed)
    zeros = sparse.csr_matrix((n, n))
    to_m = [
        sparse.hstack([sparse.diags(KAPPA_SCALE * state.speed2 * nu[:, c]), sparse.diags(e[:, c])])
        for c in (0, 1)
    ]  # [a, tau] -> M_c
    E = sparse.vstack(
        [
            sparse.hstack([dres[c] @ dh - B @ sparse.diags(gate_dir[:, c]), A @ to_m[c]])
            for c in (0, 1)
        ],
        format="csr",
    )
    r = np.concatenate([B @ points[:, 0], B @ points[:, 1]])
    # kappa = cross(p', M) / |p'|^3:  d kappa = da + dp' . g,
    # g = (M_y, -M_x) / |p'|^3 - 3 kappa e / |p'|
    speed = np.sqrt(state.speed2)
    M, kappa = state.second, state.curvature
    g = (
        np.column_stack([M[:, 1], -M[:, 0]]) / speed[:, None] ** 3
        - 3.0 * (kappa / speed)[:, None] * e
    )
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
        + sparse.hstack(
            [
                sparse.diags(kappa / KAPPA_SCALE / (2.0 * np.sqrt(w * w_ref))) @ dw,
                sparse.csr_matrix((n, 2 * n)),
            ]
        )
    )
    return CurvatureModel(E, r, L, ell, z0, R, root * ell, w_ref)


# --- the bounded QP (Clarabel) -------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class QpSolution:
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


def solve_bounded_qp(
    P, q, E, r, lo, hi, settings: ClarabelSettings = ClarabelSettings()
) -> QpSolution:
    """Minimize ``0.5 z'Pz + q'z`` subject to ``E z = r`` and ``lo <= z[:nb] <= hi`` with
    Clarabel.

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
    for key, value in asdict(settings).items():
        setattr(opts, key, value)
    cones = [clarabel.ZeroConeT(m), clarabel.NonnegativeConeT(2 * nb)]
    solver = clarabel.DefaultSolver(
        sparse.triu(P, format="csc"), np.asarray(q, dtype=float), A, b, cones, opts
    )
    sol = solver.solve()
    status = str(sol.status)
    x, y = np.array(sol.x, dtype=float), np.array(sol.z, dtype=float)
    if status not in ("Solved", "AlmostSolved") or not np.all(np.isfinite(x)):
        return QpSolution(None, None, None, status, int(sol.iterations))
    return QpSolution(x, y[m + nb :], y[m : m + nb], status, int(sol.iterations))


def solve_curvature_qp(
    model: CurvatureModel, u_lo, u_hi, settings: ClarabelSettings = ClarabelSettings()
) -> QpSolution:
    """``min |R z - rho|^2`` (the linearized ``sum w kappa^2``) subject to ``E z = r`` and
    ``u_lo <= u <= u_hi`` [m], with Clarabel."""
    shut = u_hi - u_lo < MIN_GAP
    u_lo, u_hi = np.where(shut, u_lo - MIN_GAP, u_lo), np.where(shut, u_hi + MIN_GAP, u_hi)
    P = 2.0 * (model.R.T @ model.R)
    q = -2.0 * (model.R.T @ model.rho)
    return solve_bounded_qp(P, q, model.E, model.r, u_lo, u_hi, settings)
