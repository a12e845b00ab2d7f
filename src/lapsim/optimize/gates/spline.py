"""The line through the design gates: a cubic spline with fixed knots as sparse linear maps of
the gate points, its sampled geometry (curvature, segment lengths) and that geometry's adjoint,
and the lap time on it with its gradient in the design lambdas."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from lapsim._jit import njit
from lapsim.simulate.adjoint import lap_time_sensitivities, sampled_lap_time
from lapsim.simulate.codes import Status

#: Entries of the spline's influence matrix ``Z`` below this share of their column's largest
#: are dropped (they decay by 0.27 per knot, so about 16 knots each side are kept). [-]
BASIS_TOL = 1e-9
#: Knots each side of a column in the windowed solve for ``Z`` (error ~0.27^40). [-]
_WINDOW = 40


def _spline_rows(h: np.ndarray, closed: bool, m: int):
    """Tridiagonal rows of ``A M = C P`` (sub, diagonal, super of A and of C)."""
    if closed:
        hp, hn = np.roll(h, 1), h  # spacing before and after each knot
    else:
        hp = np.concatenate([[1.0], h])
        hn = np.concatenate([h, [1.0]])
    a = np.column_stack([hp / 6.0, (hp + hn) / 3.0, hn / 6.0])
    c = np.column_stack([1.0 / hp, -1.0 / hp - 1.0 / hn, 1.0 / hn])
    if not closed:  # natural ends: M = 0
        a[0], a[-1] = (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)
        c[0], c[-1] = 0.0, 0.0
    return a, c


def _dense_influence(a: np.ndarray, c: np.ndarray, closed: bool) -> np.ndarray:
    m = len(a)
    big_a, big_c = np.zeros((m, m)), np.zeros((m, m))
    for mat, rows in ((big_a, a), (big_c, c)):
        for off, col in ((-1, 0), (0, 1), (1, 2)):
            i = np.arange(m)
            j = i + off
            keep = (j >= 0) & (j < m) if not closed else np.ones(m, dtype=bool)
            np.add.at(mat, (i[keep], j[keep] % m), rows[keep, col])
    return np.linalg.solve(big_a, big_c)


@njit(cache=True, nogil=True)
def _windowed_influence(a, c, closed, half):
    """Columns of ``Z = A^-1 C`` solved on ``2 half + 1`` knots around each column (Thomas
    algorithm, zero second derivative outside the window): rows, cols, values."""
    m = a.shape[0]
    size = 2 * half + 1
    rows = np.empty(m * size, dtype=np.int64)
    cols = np.empty(m * size, dtype=np.int64)
    vals = np.empty(m * size)
    sub = np.empty(size)
    diag = np.empty(size)
    sup = np.empty(size)
    rhs = np.empty(size)
    idx = np.empty(size, dtype=np.int64)
    count = 0
    for j in range(m):
        lo = j - half
        hi = j + half
        if not closed:
            lo = max(lo, 0)
            hi = min(hi, m - 1)
        w = hi - lo + 1
        for r in range(w):
            q = lo + r
            if closed:
                q = q % m
            idx[r] = q
            sub[r] = a[q, 0] if r > 0 else 0.0
            diag[r] = a[q, 1]
            sup[r] = a[q, 2] if r < w - 1 else 0.0
            # column j of C: C[j-1, j] = c[j-1, 2], C[j, j] = c[j, 1], C[j+1, j] = c[j+1, 0]
            if q == j:
                rhs[r] = c[q, 1]
            elif q == (j - 1) % m and (closed or j > 0):
                rhs[r] = c[q, 2]
            elif q == (j + 1) % m and (closed or j < m - 1):
                rhs[r] = c[q, 0]
            else:
                rhs[r] = 0.0
        for r in range(1, w):  # Thomas: eliminate the sub-diagonal
            f = sub[r] / diag[r - 1]
            diag[r] -= f * sup[r - 1]
            rhs[r] -= f * rhs[r - 1]
        rhs[w - 1] /= diag[w - 1]
        for r in range(w - 2, -1, -1):
            rhs[r] = (rhs[r] - sup[r] * rhs[r + 1]) / diag[r]
        for r in range(w):
            rows[count] = idx[r]
            cols[count] = j
            vals[count] = rhs[r]
            count += 1
    return rows[:count], cols[:count], vals[:count]


def spline_influence(h: np.ndarray, closed: bool) -> sparse.csr_matrix:
    """Sparse ``Z`` with ``M = Z P``: the knot second derivatives of the interpolating cubic
    spline (periodic, or natural ends when open) from the knot values.

    Parameters
    ----------
    h : ndarray, shape (m,) closed or (m - 1,) open
        Knot spacings of the spline parameter, > 0. [m]
    closed : bool
        Periodic spline.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (m, m)
        Entries below :data:`BASIS_TOL` times their column's largest dropped. [m^-2]

    Examples
    --------
    Uniform knots: moving one point changes the second derivatives by a factor
    ``-(2 - sqrt(3))`` less per knot away from it, and only 16 knots each side are kept.

    >>> z = spline_influence(np.ones(40), closed=True)
    >>> round(float(z[26, 20] / z[25, 20]), 3), z[:, 20].nnz
    (-0.268, 33)
    """
    m = len(h) if closed else len(h) + 1
    a, c = _spline_rows(np.asarray(h, dtype=float), closed, m)
    if m <= 2 * _WINDOW + 3:
        z = sparse.coo_matrix(_dense_influence(a, c, closed))
        rows, cols, vals = z.row, z.col, z.data
    else:
        rows, cols, vals = _windowed_influence(a, c, closed, _WINDOW)
    col_max = np.zeros(m)
    np.maximum.at(col_max, cols, np.abs(vals))
    keep = np.abs(vals) > BASIS_TOL * col_max[cols]
    return sparse.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(m, m))


@dataclass(frozen=True, slots=True, eq=False)
class GateSpline:
    """The line through the design gates as fixed sparse maps from the gate points.

    Attributes
    ----------
    gates : ndarray of int, shape (m,)
        Track station of each design gate, increasing.
    closed : bool
        Periodic spline (closed track) or natural ends (open course).
    left, span : ndarray, shape (m, 2)
        Left end of each design gate and ``right - left``. [m]
    knots : ndarray, shape (m + 1,) closed or (m,) open
        Fixed spline parameter of each design gate (closed: plus the seam). [m]
    influence : scipy.sparse.csr_matrix, shape (m, m)
        ``M = Z P`` (knot second derivatives). [m^-2]
    weights : tuple of three scipy.sparse.csr_matrix, shape (n_s, m)
        Position, first and second parameter derivative at the samples from the points.
    stacked, stacked_t : scipy.sparse.csr_matrix, shape (3 n_s, m) and (m, 3 n_s)
        The three stacked (one product evaluates them all) and the transpose (adjoint).
    """

    gates: np.ndarray
    closed: bool
    left: np.ndarray
    span: np.ndarray
    knots: np.ndarray
    influence: sparse.csr_matrix
    weights: tuple
    stacked: sparse.csr_matrix
    stacked_t: sparse.csr_matrix

    @property
    def size(self) -> int:
        """Number of design gates."""
        return len(self.gates)

    def points(self, lam: np.ndarray) -> np.ndarray:
        """Gate points ``left + lam * span``, ``(m, 2)``. [m]"""
        return self.left + np.asarray(lam, dtype=float)[:, None] * self.span


def sample_weights(knots, z, interval, frac, derivatives: bool = True):
    """Position, first and second derivative weights of the spline at parameters
    ``knots[interval] + frac * h[interval]`` on the knot values, as ``(n_s, m)`` sparse
    matrices (``z`` from :func:`spline_influence`); only the position without
    ``derivatives``."""
    m = z.shape[0]
    h = np.diff(knots)
    hs = h[interval]
    b = np.asarray(frac, dtype=float)
    a = 1.0 - b
    ns = len(interval)
    rows = np.concatenate([np.arange(ns), np.arange(ns)])
    cols = np.concatenate([interval, (interval + 1) % m])

    def pair(w0, w1):
        return sparse.csr_matrix((np.concatenate([w0, w1]), (rows, cols)), shape=(ns, m))

    pos = pair(a, b) + pair((a**3 - a) * hs**2 / 6.0, (b**3 - b) * hs**2 / 6.0) @ z
    if not derivatives:
        return (sparse.csr_matrix(pos),)
    d1 = pair(-1.0 / hs, 1.0 / hs) + pair(-(3 * a**2 - 1) * hs / 6.0, (3 * b**2 - 1) * hs / 6.0) @ z
    d2 = pair(a, b) @ z
    return tuple(sparse.csr_matrix(w) for w in (pos, d1, d2))


def build_spline(track, gates, lam_ref, sample_step: float | None = None) -> GateSpline:
    """The spline of the line through ``gates`` with knots fixed at the reference line.

    Parameters
    ----------
    track : Track
        The track.
    gates : array_like of int, shape (m,)
        Increasing station indices of the design gates (open: the first and last station).
    lam_ref : array_like, shape (m,)
        Lambda of the reference line at the design gates; its chord lengths fix the knots.
    sample_step : float, optional
        Wanted spacing of the samples, default the track's station spacing. [m]
    """
    gates = np.asarray(gates, dtype=np.int64)
    closed = bool(track.closed)
    left = np.asarray(track.gate_left[gates], dtype=float)
    span = np.asarray(track.gate_right[gates], dtype=float) - left
    ref = left + np.asarray(lam_ref, dtype=float)[:, None] * span
    nxt = np.roll(ref, -1, axis=0) if closed else ref[1:]
    h = np.hypot(*(nxt - ref[: len(nxt)]).T)
    knots = np.concatenate([[0.0], np.cumsum(h)])
    step = sample_step or track.length / (len(track) if closed else len(track) - 1)
    count = np.maximum(1, np.rint(h / step).astype(np.int64))
    interval = np.repeat(np.arange(len(h)), count)
    frac = np.concatenate([np.arange(q) / q for q in count])
    if not closed:  # the end point of an open course
        interval = np.append(interval, len(h) - 1)
        frac = np.append(frac, 1.0)
    z = spline_influence(h, closed)
    weights = sample_weights(knots, z, interval, frac)
    stacked = sparse.csr_matrix(sparse.vstack(weights))
    return GateSpline(
        gates, closed, left, span, knots, z, weights, stacked, sparse.csr_matrix(stacked.T)
    )


@dataclass(frozen=True, slots=True, eq=False)
class LineGeometry:
    """The sampled line: what the simulation reads, plus what the adjoint needs.

    ``points``, ``d1``, ``d2`` are ``(n_s, 2)`` [m, -, 1/m]; ``curvature`` [1/m] and
    ``segment_length`` [m] have ``n_s`` entries (open: the last segment length is 0).
    """

    points: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    curvature: np.ndarray
    segment_length: np.ndarray
    closed: bool


def _arc_factor(u):
    """``asin(u) / u`` and its derivative (series for small u)."""
    small = u < 1e-3
    us = np.where(small, 0.5, np.minimum(u, 1.0 - 1e-12))
    f = np.where(small, 1.0 + u * u / 6.0, np.arcsin(us) / us)
    df = np.where(small, u / 3.0, (1.0 / np.sqrt(1.0 - us * us) - f) / us)
    return f, df


def line_geometry(spline: GateSpline, lam) -> LineGeometry:
    """Sample the line through the design gates at ``lam`` (shape (m,)). [-]"""
    pts = spline.points(lam)
    ns = spline.weights[0].shape[0]
    all3 = spline.stacked @ pts
    r, d1, d2 = all3[:ns], all3[ns : 2 * ns], all3[2 * ns :]
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
    chord, u, _ = _chords(r, kappa, spline.closed)
    seg = chord * _arc_factor(u)[0]
    if not spline.closed:
        seg = np.append(seg, 0.0)
    return LineGeometry(r, d1, d2, kappa, seg, spline.closed)


def _chords(r, kappa, closed):
    nxt = np.roll(r, -1, axis=0) if closed else r[1:]
    e = nxt - r[: len(nxt)]
    chord = np.hypot(e[:, 0], e[:, 1])
    k_end = np.roll(kappa, -1) if closed else kappa[1:]
    ksum = kappa[: len(chord)] + k_end[: len(chord)]
    u = np.minimum(0.25 * chord * np.abs(ksum), 1.0)
    return chord, u, (e, ksum)


def geometry_adjoint(spline: GateSpline, geom: LineGeometry, g_kappa, g_seg) -> np.ndarray:
    """Gradient with respect to the design lambdas from ``dT/dkappa`` and ``dT/dseg``.

    Parameters
    ----------
    g_kappa : ndarray, shape (n_s,)
        Sensitivity to the curvature at each sample. [s m]
    g_seg : ndarray, shape (n_s,)
        Sensitivity to each segment length (open: the last entry is ignored). [s m^-1]

    Returns
    -------
    ndarray, shape (m,)
        ``dT / d lam``. [s]
    """
    r, d1, d2, kappa = geom.points, geom.d1, geom.d2, geom.curvature
    chord, u, (e, ksum) = _chords(r, kappa, spline.closed)
    ns, nc = len(r), len(chord)
    gs = np.asarray(g_seg, dtype=float)[:nc]
    f, df = _arc_factor(u)
    live = u < 1.0
    du_dc = np.where(live, 0.25 * np.abs(ksum), 0.0)
    du_dk = np.where(live, 0.25 * chord * np.sign(ksum), 0.0)
    dseg_dc = f + chord * df * du_dc
    dseg_dk = chord * df * du_dk
    gk = np.array(g_kappa, dtype=float)
    gk[:nc] += gs * dseg_dk
    nxt = (np.arange(nc) + 1) % ns
    np.add.at(gk, nxt, gs * dseg_dk)
    unit = e / chord[:, None]
    g_r = np.zeros((ns, 2))
    g_r[:nc] -= (gs * dseg_dc)[:, None] * unit
    np.add.at(g_r, nxt, (gs * dseg_dc)[:, None] * unit)
    x1, y1, x2, y2 = d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1]
    q = x1 * x1 + y1 * y1
    cross = x1 * y2 - y1 * x2
    q15, q25 = q**1.5, q**2.5
    g_d1 = gk[:, None] * np.column_stack(
        [y2 / q15 - 3 * cross * x1 / q25, -x2 / q15 - 3 * cross * y1 / q25]
    )
    g_d2 = gk[:, None] * np.column_stack([-y1 / q15, x1 / q15])
    g_p = spline.stacked_t @ np.vstack([g_r, g_d1, g_d2])
    return np.sum(g_p * spline.span, axis=1)


def lap_time(spline: GateSpline, pv, lam) -> float:
    """Lap time of the line through the design gates at ``lam``; inf if the car stalls. [s]"""
    return sampled_lap_time(pv, line_geometry(spline, lam))


def lap_time_gradient(spline: GateSpline, pv, lam):
    """Lap time and its gradient with respect to the design lambdas (the adjoint of
    :func:`lapsim.simulate.adjoint.lap_time_sensitivities`, then :func:`geometry_adjoint`).

    Parameters
    ----------
    spline : GateSpline
        From :func:`build_spline`.
    pv : lapsim.vehicle.params.PackedVehicle
        The packed car (:func:`lapsim.simulate.lap.packed`).
    lam : ndarray, shape (m,)
        Lambda at the design gates. [-]

    Returns
    -------
    lap_time : float
        [s]; inf if the car stalls (the gradient is then zero).
    gradient : ndarray, shape (m,)
        [s]
    info : GradientInfo
    """
    geom = line_geometry(spline, lam)
    lap, info = lap_time_sensitivities(pv, geom)
    if info.status == Status.STALLED:
        return lap, np.zeros(spline.size), info
    grad = geometry_adjoint(spline, geom, info.g_kappa, info.g_seg)
    return lap, grad, info
