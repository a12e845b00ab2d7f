"""Lap time of a line through the gates and its gradient with respect to the gate lambdas.

The line
--------
The design variables are ``lam_k``, one per *design gate* ``k`` (a subset of the track's
stations). The gate points ``P_k = left_k + lam_k (right_k - left_k)`` are joined by an
interpolating cubic spline (periodic when closed, natural ends when open) whose knot parameters
``t_k`` are **fixed** (the chord lengths of a reference line, normally the start line). With the
knots fixed the spline is linear in the points: its second derivatives at the knots are
``M = Z P`` with ``Z = A^-1 C`` from the tridiagonal spline system (de Boor, ch. IV), and the
line is evaluated for the lap simulation at fixed parameter sub-samples ``tau_s`` (about one
per track step). Position, first and second derivative at every sample are then fixed sparse
linear maps of ``P``: ``r = W0 P``, ``r' = W1 P``, ``r'' = W2 P``. ``Z`` is dense but its entries
decay by ``2 - sqrt(3) = 0.27`` per knot away from the diagonal, so it is computed column by
column on a window of knots and truncated where it falls below :data:`BASIS_TOL`; moving one
gate then changes the samples only within about a dozen knots of it.

The simulation reads curvature ``kappa = (x' y'' - y' x'') / |r'|^3`` at each sample and the
segment lengths (chords bent into circular arcs of the mean end curvature, as
:class:`lapsim.track.path.Path` does), so ``d(kappa, seg) / d lam`` is sparse and exact (chain
rule, no finite differences).

The lap time
------------
``T = sum dt`` from :func:`lapsim.simulate.kernel.simulate`. Its gradient with respect to the
curvature and segment length of every sample comes from an adjoint (reverse) sweep of the
simulation's three stages, with the discrete decisions of the nominal run (gear, shift in
progress, which of the bound / backward profile / reach binds) held fixed:

1. speed bound: ``d bound / d kappa`` by the implicit function theorem on the cornering margin
   (``lateral_capacity - m v^2 |kappa|`` = 0), its partial derivatives by central differences;
2. backward pass ``back_i = min(bound_i, reach(back_{i+1}, kappa_i, seg_i))``: where the reach
   binds, its partial derivatives by forward differences of the kernel's own
   ``brake_capacity`` / ``resistance``;
3. forward pass, a recursion in the continuous state (speed, delivered torque, previous time
   step): each step is replayed by :func:`_drive_step` (the kernel's forward step after the
   gear decision, built from the kernel's own functions) *at the kernel's recorded state*, and
   its 4 x 6 Jacobian is taken by forward differences; a closed lap's periodic start state is
   handled by repeating the reverse sweep with the start state's adjoint as the end state's
   seed. Where the speed is exactly the cornering bound (the apex), the friction ellipse
   ``sqrt(1 - (m v^2 kappa / capacity)^2)`` sits on its singular edge: the partial derivatives in
   speed and curvature are both huge and cancel (a brute-force check was off by a factor 50
   before this was handled). There the speed is a function of that point's own curvature,
   ``v = bound(kappa)``, so the step is differentiated along ``(d bound / d kappa, 1)`` and no
   adjoint flows back through the speed.

One gradient costs a simulation, 7 step evaluations per point and a few sparse products, about
4-5 simulations' worth whatever the number of gates (measured in ``benchmarks/bench_gates.py``;
a finite-difference gradient costs two simulations per gate). Against central differences with
a small step it agrees to a cosine of 0.9999 and a norm ratio within 1-2 % (fsg, Monza; see
``tests/unit/optimize/test_gates.py``). The lap time is only piecewise smooth, so differences
with steps of 1e-4..1e-3 in lambda straddle gear switches and do not agree with anything.
The replay calls the kernel's own step (:func:`lapsim.simulate.kernel.drive_step`) and so
reproduces the kernel's speeds bit for bit (:attr:`GradientInfo.replay_error`, tested).

Between design gates
--------------------
:func:`station_lambda` cuts every track gate with the spline (Newton on the spline parameter),
which gives the lambdas of :meth:`Track.line` for the returned line; :func:`station_map`
linearizes those lambdas in the design lambdas, so the optimizer can keep the line inside the
bounds at every station and not only at the design gates (a line clipped at the stations
afterwards has kinks whose curvature spikes cost tenths of a second).

References
----------
C. de Boor, "A Practical Guide to Splines", Springer 1978, ch. IV (the cubic spline system).
A. Griewank and A. Walther, "Evaluating Derivatives", 2nd ed., SIAM 2008 (reverse mode of a
recursion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import sparse

from lapsim.simulate import kernel
from lapsim.simulate.adjoint import lap_time_sensitivities, sampled_lap_time

#: Entries of the spline's influence matrix ``Z`` below this share of their column's largest
#: are dropped (they decay by 0.27 per knot, so about 16 knots each side are kept). [-]
BASIS_TOL = 1e-9
#: Knots each side of a column in the windowed solve for ``Z`` (error ~0.27^40). [-]
_WINDOW = 40


# --- the spline parameterisation ------------------------------------------------------------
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
    return GateSpline(gates, closed, left, span, knots, z, weights, stacked,
                      sparse.csr_matrix(stacked.T))


# --- geometry of the sampled line and its adjoint ----------------------------------------------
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
    r, d1, d2 = all3[:ns], all3[ns:2 * ns], all3[2 * ns:]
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
    g_d1 = gk[:, None] * np.column_stack([y2 / q15 - 3 * cross * x1 / q25,
                                          -x2 / q15 - 3 * cross * y1 / q25])
    g_d2 = gk[:, None] * np.column_stack([-y1 / q15, x1 / q15])
    g_p = spline.stacked_t @ np.vstack([g_r, g_d1, g_d2])
    return np.sum(g_p * spline.span, axis=1)


# --- the lap time and its gradient -------------------------------------------------------------
def lap_time(spline: GateSpline, pv, lam) -> float:
    """Lap time of the line through the design gates at ``lam``; inf if the car stalls. [s]"""
    return sampled_lap_time(pv, line_geometry(spline, lam))


def lap_time_gradient(spline: GateSpline, pv, lam):
    """Lap time and its gradient with respect to the design lambdas (see the module docstring).

    Parameters
    ----------
    spline : GateSpline
        From :func:`build_spline`.
    pv : lapsim.simulate.params.PackedVehicle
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
    if info.status == kernel.STATUS_STALLED:
        return lap, np.zeros(spline.size), info
    grad = geometry_adjoint(spline, geom, info.g_kappa, info.g_seg)
    return lap, grad, info


# --- from the design gates to every gate of the track ----------------------------------------
def _evaluate(spline: GateSpline, pts: np.ndarray, second: np.ndarray, tau: np.ndarray):
    """Position and first derivative of the spline at parameters ``tau`` (inside the knots)."""
    t = spline.knots
    m = spline.size
    k = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, len(t) - 2)
    h = t[k + 1] - t[k]
    b = ((tau - t[k]) / h)[:, None]
    a = 1.0 - b
    k1 = (k + 1) % m
    p0, p1, m0, m1 = pts[k], pts[k1], second[k], second[k1]
    hh = h[:, None]
    r = a * p0 + b * p1 + ((a**3 - a) * m0 + (b**3 - b) * m1) * hh**2 / 6.0
    d1 = (p1 - p0) / hh + (-(3 * a**2 - 1) * m0 + (3 * b**2 - 1) * m1) * hh / 6.0
    return r, d1


def station_lambda(track, spline: GateSpline, lam, tau0=None) -> np.ndarray:
    """Lambda at every gate of ``track`` where the line through the design gates crosses it.

    Each gate is cut with the spline by Newton's method on the spline parameter (started
    where the station lies between its two design gates); a gate that Newton does not settle
    on within 1 um takes the lambda interpolated linearly between the design gates instead.

    Returns
    -------
    ndarray, shape (n,)
        In [0, 1]. [-]
    """
    return np.clip(_cut_gates(track, spline, lam, tau0)[0], 0.0, 1.0)


def station_map(track, spline: GateSpline, lam, tau0=None):
    """Lambda at every station as an affine function ``c + A lam`` of the design lambdas,
    linearized at ``lam``: the spline point at the parameter where it crosses the station's
    gate now, projected on that gate (exact at ``lam``; moving the line slides the crossing
    along it, a second-order error).

    Returns
    -------
    c : ndarray, shape (n,)
        [-]
    A : scipy.sparse.csr_matrix, shape (n, m)
        [-]
    tau : ndarray, shape (n,)
        The spline parameter of each crossing (a warm start for the next call). [m]
    """
    _, tau, ok = _cut_gates(track, spline, lam, tau0)
    t = spline.knots
    k = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, len(t) - 2)
    frac = np.clip((tau - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0)
    w = sample_weights(t, spline.influence, k, frac, derivatives=False)[0].tocoo()
    left = np.asarray(track.gate_left, dtype=float)
    span = np.asarray(track.gate_right, dtype=float) - left
    width2 = np.sum(span * span, axis=1)
    i, j = w.row, w.col
    keep = ok[i]
    i, j, v = i[keep], j[keep], w.data[keep]
    along = np.sum(spline.span[j] * span[i], axis=1) / width2[i]
    offset = np.sum((spline.left[j] - left[i]) * span[i], axis=1) / width2[i]
    n = len(track)
    c = np.bincount(i, v * offset, minlength=n)
    a = sparse.csr_matrix((v * along, (i, j)), shape=(n, spline.size))
    return c, a, tau


def _cut_gates(track, spline: GateSpline, lam, tau0=None):
    """Where the spline crosses every gate: lambda, spline parameter and a success mask."""
    lam = np.asarray(lam, dtype=float)
    n = len(track)
    gates, t = spline.gates, spline.knots
    closed = spline.closed
    pts = spline.points(lam)
    second = spline.influence @ pts
    station = np.arange(n)
    g_ext = np.append(gates, gates[0] + n) if closed else gates
    k = np.clip(np.searchsorted(g_ext, station, side="right") - 1, 0, len(g_ext) - 2)
    frac = (station - g_ext[k]) / (g_ext[k + 1] - g_ext[k])
    lam_ext = np.append(lam, lam[0]) if closed else lam
    guess = lam_ext[k] + frac * (lam_ext[k + 1] - lam_ext[k])
    tau = t[k] + frac * (t[k + 1] - t[k]) if tau0 is None else np.array(tau0, dtype=float)
    left = np.asarray(track.gate_left, dtype=float)
    span = np.asarray(track.gate_right, dtype=float) - left
    width = np.hypot(span[:, 0], span[:, 1])
    lo_t, hi_t = t[0], t[-1]
    for it in range(13):
        r, d1 = _evaluate(spline, pts, second, tau)
        f = span[:, 0] * (r[:, 1] - left[:, 1]) - span[:, 1] * (r[:, 0] - left[:, 0])
        if it == 12 or np.max(np.abs(f) / width) < 1e-9:
            break
        df = span[:, 0] * d1[:, 1] - span[:, 1] * d1[:, 0]
        tau = tau - f / np.where(df != 0.0, df, 1.0)
        tau = np.mod(tau - lo_t, hi_t - lo_t) + lo_t if closed else np.clip(tau, lo_t, hi_t)
    mu = np.sum((r - left) * span, axis=1) / width**2
    ok = (np.abs(f) / width < 1e-6) & (mu >= -0.5) & (mu <= 1.5) & (np.abs(mu - guess) < 0.5)
    out = np.where(ok, mu, guess)
    out[gates] = lam
    ok[gates] = False  # the design gates carry their own bounds
    return out, tau, ok
