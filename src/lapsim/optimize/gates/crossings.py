"""Where the line through the design gates crosses every gate of the track: the lambdas of
the returned line, and their linearization in the design lambdas (to keep the line inside the
bounds at every station)."""

from __future__ import annotations

import numpy as np
from scipy import sparse

from lapsim.optimize.gates.spline import GateSpline, sample_weights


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
