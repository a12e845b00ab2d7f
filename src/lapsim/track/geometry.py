"""Plane-curve geometry: cubic-spline fits, arc length, uniform resampling and curvature.

Pure functions on ``(m, 2)`` point arrays in metres. A *closed* polyline never repeats its
first point; the closing segment from the last point back to the first is implied.

Splines are parameterised by cumulative chord length ``t`` (so ``t`` is close to, but not
exactly, arc length). Closed curves use ``bc_type="periodic"``, so position, first and second
derivative match at the seam; open curves use ``"not-a-knot"``. The splines are
:class:`lapsim.track.cubic.CubicSpline` (SciPy's ``CubicSpline`` arithmetic in NumPy, so that
loading a track does not import SciPy). Resampling then inverts the
spline's own arc length (Gauss-Legendre quadrature plus Newton steps), which makes the
resampled step uniform to about 1e-9 relative.

Heading is the angle of the tangent from +x, counter-clockwise positive; curvature
``kappa = (x' y'' - y' x'') / (x'^2 + y'^2)^1.5`` is positive for left (counter-clockwise)
turns. See ``docs/conventions.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lapsim.errors import TrackError
from lapsim.track.cubic import CubicSpline

if TYPE_CHECKING:  # scipy is imported where it is used: a bad file fails before paying for it
    from scipy.spatial import cKDTree

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(6)
_NEWTON_STEPS = 4
MAX_STATIONS = 5e6  # refuse to resample into more points than this


@dataclass(frozen=True, slots=True, eq=False)
class Resampled:
    """A curve resampled at a uniform arc-length step.

    Attributes
    ----------
    points : ndarray, shape (n, 2)
        Resampled points in curve order. [m]
    heading : ndarray, shape (n,)
        Tangent angle, unwrapped (continuous). [rad]
    curvature : ndarray, shape (n,)
        Signed curvature from the spline derivatives, > 0 turning left. [1/m]
    distance : ndarray, shape (n,)
        Arc length of each point from the spline's start (includes any ``start`` offset). [m]
    knot_distance : ndarray, shape (m,)
        Arc length of each input point along the spline (for interpolating attached data). [m]
    length : float
        Total arc length of the spline (closed: including the closing segment). [m]
    """

    points: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    distance: np.ndarray
    knot_distance: np.ndarray
    length: float


def segment_lengths(points: np.ndarray, closed: bool) -> np.ndarray:
    """Euclidean length of each polyline segment.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        Polyline vertices. [m]
    closed : bool
        Include the segment from the last point back to the first.

    Returns
    -------
    ndarray, shape (n,) if closed else (n - 1,)
        Segment ``i`` goes from point ``i`` to point ``(i + 1) % n``. [m]

    >>> segment_lengths(np.array([[0.0, 0.0], [3.0, 4.0]]), closed=False)
    array([5.])
    """
    nxt = np.roll(points, -1, axis=0) if closed else points[1:]
    return np.hypot(*(nxt - points[: len(nxt)]).T)


def polyline_length(points: np.ndarray, closed: bool) -> float:
    """Piecewise-linear length of a polyline. [m]"""
    return float(segment_lengths(points, closed).sum())


def fit_spline(points: np.ndarray, closed: bool) -> CubicSpline:
    """Interpolating cubic spline through ``points``, parameterised by chord length.

    Parameters
    ----------
    points : ndarray, shape (m, 2)
        Points in curve order, no two consecutive ones equal; a closed curve does not
        repeat its first point. [m]
    closed : bool
        Periodic spline (C2 at the seam) if True, not-a-knot ends otherwise.

    Returns
    -------
    CubicSpline
        Vector-valued spline ``t -> (x, y)``; for closed curves its last knot is the first
        point again.
    """
    pts = np.vstack([points, points[:1]]) if closed else np.asarray(points, dtype=float)
    chord = np.hypot(*np.diff(pts, axis=0).T)
    if np.any(chord <= 0.0):
        i = int(np.flatnonzero(chord <= 0.0)[0])
        raise TrackError(
            f"fit_spline: points {i + 1} and {i + 2} coincide; consecutive points must differ"
        )
    t = np.concatenate([[0.0], np.cumsum(chord)])
    if not np.all(np.diff(t) > 0):
        raise TrackError("fit_spline: the points are too close together for their coordinates")
    return CubicSpline(t, pts, bc_type="periodic" if closed else "not-a-knot")


def _speed(spline: CubicSpline, t: np.ndarray) -> np.ndarray:
    d = spline(t, 1)
    return np.hypot(d[..., 0], d[..., 1])


def _integrate_speed(spline: CubicSpline, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Arc length from ``a`` to ``b`` (elementwise, within one spline piece)."""
    half = 0.5 * (b - a)
    tt = (0.5 * (a + b))[:, None] + half[:, None] * _GAUSS_X[None, :]
    return half * (_speed(spline, tt) @ _GAUSS_W)


def knot_arc_length(spline: CubicSpline) -> np.ndarray:
    """Cumulative arc length of the spline at each of its knots.

    Returns
    -------
    ndarray, shape (m,)
        Starts at 0; the last value is the spline's total length. [m]
    """
    t = spline.x
    return np.concatenate([[0.0], np.cumsum(_integrate_speed(spline, t[:-1], t[1:]))])


def parameter_at_arc_length(spline: CubicSpline, knot_s: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spline parameter at arc lengths ``s`` (clipped to the spline's extent).

    Parameters
    ----------
    spline : CubicSpline
        From :func:`fit_spline`.
    knot_s : ndarray
        From :func:`knot_arc_length`. [m]
    s : ndarray
        Arc lengths from the spline's start, in ``[0, knot_s[-1]]``. [m]
    """
    t_knot = spline.x
    s = np.clip(np.asarray(s, dtype=float), 0.0, knot_s[-1])
    k = np.clip(np.searchsorted(knot_s, s, side="right") - 1, 0, len(t_knot) - 2)
    t0, t1, s0, s1 = t_knot[k], t_knot[k + 1], knot_s[k], knot_s[k + 1]
    t = t0 + (s - s0) / (s1 - s0) * (t1 - t0)
    for _ in range(_NEWTON_STEPS):
        residual = s0 + _integrate_speed(spline, t0, t) - s
        t = np.clip(t - residual / _speed(spline, t), t0, t1)
    return t


def heading_from_derivative(d1: np.ndarray) -> np.ndarray:
    """Unwrapped tangent angle from first derivatives ``(n, 2)``. [rad]"""
    return np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))


def curvature_from_derivatives(d1: np.ndarray, d2: np.ndarray) -> np.ndarray:
    """Signed curvature ``(x'y'' - y'x'') / (x'^2 + y'^2)^1.5`` from ``(n, 2)`` derivatives.

    Returns
    -------
    ndarray, shape (n,)
        > 0 for left (counter-clockwise) turns. [1/m]

    >>> d1 = np.array([[0.0, 2.0]]); d2 = np.array([[-0.4, 0.0]])   # circle R = 10 m
    >>> curvature_from_derivatives(d1, d2)
    array([0.1])
    """
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return cross / np.hypot(d1[:, 0], d1[:, 1]) ** 3


def left_normal(heading: np.ndarray) -> np.ndarray:
    """Unit normal pointing left of the direction of travel (heading + 90 deg), ``(n, 2)``."""
    return np.column_stack([-np.sin(heading), np.cos(heading)])


def sample_spline(spline: CubicSpline, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, heading [rad] and curvature [1/m] of the spline at parameters ``t``."""
    d1 = spline(t, 1)
    return spline(t), heading_from_derivative(d1), curvature_from_derivatives(d1, spline(t, 2))


def resample_spline(
    spline: CubicSpline,
    step: float,
    closed: bool,
    start: float = 0.0,
    end: float | None = None,
) -> Resampled:
    """Resample a spline at a uniform arc-length step.

    Parameters
    ----------
    spline : CubicSpline
        From :func:`fit_spline`.
    step : float
        Wanted spacing, > 0; the actual spacing is the length divided by the nearest whole
        number of steps, so it is uniform. [m]
    closed : bool
        Closed: ``n`` points cover the whole loop starting at ``start`` (wrapping around),
        the first point is not repeated. Open: points from ``start`` to ``end`` inclusive.
    start, end : float
        Arc-length interval; ``end`` defaults to the spline's length (open only). [m]
    """
    knot_s = knot_arc_length(spline)
    total = float(knot_s[-1])
    span = total if closed or end is None else float(end) - start
    if not (np.isfinite(span) and span / step <= MAX_STATIONS):
        raise TrackError(
            f"resampling {span:.6g} m at a step of {step:g} m would give more than "
            f"{MAX_STATIONS:g} points; check the coordinates and the step"
        )
    if closed:
        n = max(4, int(round(total / step)))
        s = np.mod(start + np.arange(n) * (total / n), total)
    else:
        stop = total if end is None else float(end)
        n = max(1, int(round((stop - start) / step)))
        s = np.linspace(start, stop, n + 1)
    t = parameter_at_arc_length(spline, knot_s, s)
    points, heading, kappa = sample_spline(spline, t)
    return Resampled(points, heading, kappa, s, knot_s[: len(spline.x) - int(closed)], total)


def resample_points(points: np.ndarray, closed: bool, step: float) -> Resampled:
    """Fit a spline through ``points`` and resample it at a uniform step (see
    :func:`fit_spline` and :func:`resample_spline`). [m]"""
    return resample_spline(fit_spline(points, closed), step, closed)


def distance_along_rays(
    origins: np.ndarray,
    directions: np.ndarray,
    polyline: np.ndarray,
    closed: bool,
    tree: cKDTree | None = None,
) -> np.ndarray:
    """Distance from each origin along its unit direction to the first crossing of a polyline.

    Only segments near the expected hit are tested (k nearest vertices around the point
    ``origin + d0 * direction``, ``d0`` the distance to the nearest vertex), so the cost is
    ``O(n log m)``. The polyline should be densely sampled.

    Parameters
    ----------
    origins, directions : ndarray, shape (n, 2)
        Ray starts [m] and unit directions [-].
    polyline : ndarray, shape (m, 2)
        Densely sampled curve. [m]
    closed : bool
        Whether the polyline closes back on its first vertex.
    tree : cKDTree, optional
        A tree over ``polyline`` (built if not given).

    Returns
    -------
    ndarray, shape (n,)
        Distance to the nearest crossing, ``nan`` where the ray does not cross nearby. [m]
    """
    if tree is None:
        from scipy.spatial import cKDTree

        tree = cKDTree(polyline)
    m = len(polyline)
    d0, _ = tree.query(origins)
    result = np.full(len(origins), np.nan)
    todo = np.arange(len(origins))
    for k in (12, 48):
        if len(todo) == 0:
            break
        k = min(k, m)
        probe = origins[todo] + d0[todo, None] * directions[todo]
        _, idx = tree.query(probe, k=k)
        idx = idx.reshape(len(todo), k)
        seg = np.concatenate([idx - 1, idx], axis=1)
        if closed:
            seg = np.mod(seg, m)
            valid = np.ones(seg.shape, dtype=bool)
        else:
            valid = (seg >= 0) & (seg < m - 1)
            seg = np.clip(seg, 0, m - 2)
        a = polyline[seg]
        b = polyline[(seg + 1) % m]
        o = origins[todo, None, :]
        u = directions[todo, None, :]
        e = b - a
        denom = u[..., 0] * e[..., 1] - u[..., 1] * e[..., 0]
        w = a - o
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / denom
            frac = (w[..., 0] * u[..., 1] - w[..., 1] * u[..., 0]) / denom
        hit = valid & (np.abs(denom) > 1e-12) & (frac >= -1e-9) & (frac <= 1 + 1e-9) & (dist > 0)
        dist = np.where(hit, dist, np.inf).min(axis=1)
        found = np.isfinite(dist)
        result[todo[found]] = dist[found]
        todo = todo[~found]
    return result
