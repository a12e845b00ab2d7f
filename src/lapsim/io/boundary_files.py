"""The reader of paired boundary points (``x_left_m,y_left_m,x_right_m,y_right_m``, one gate a
row, in driving order) and the track built from two boundary lines (also the cone maps',
:mod:`lapsim.io.cones`): a reference line midway, smoothed and splined, with the widths to
each boundary measured along its normals. Checks and errors as for the centre-line reader
(:mod:`lapsim.io.track_files`).
"""

from __future__ import annotations

import os

import numpy as np

from lapsim.errors import TrackError
from lapsim.io.track_files import (
    BOUNDARY_COLUMNS,
    MIN_BOUNDARY_ROWS,
    building,
    check_extent,
    check_rows,
    check_step,
    decide_closed,
    display_name,
    infer_kind,
    read_table,
    read_text,
)
from lapsim.track import geometry
from lapsim.track.track import Track


def read_boundary_points_csv(
    path: str | os.PathLike,
    *,
    step: float | None = None,
    closed: bool | None = None,
    name: str | None = None,
    source: str | None = None,
    kind: str | None = None,
) -> Track:
    """Read paired left/right boundary points (``x_left_m,y_left_m,x_right_m,y_right_m``).

    Each side is joined by a cubic spline (periodic, C2 at the seam, when closed); the
    reference line is the spline through the gate midpoints; widths are measured along its
    normal to each boundary spline. Parameters as :func:`read_centerline_csv`.
    """
    fname, text = read_text(path)
    values, rows = read_table(fname, text, BOUNDARY_COLUMNS, min_rows=MIN_BOUNDARY_ROWS)
    left, right = values[:, :2], values[:, 2:]
    mid = 0.5 * (left + right)
    mid_kept, closed = decide_closed(mid, closed)
    n = len(mid_kept)
    left, right, rows = left[:n], right[:n], rows[:n]
    for what, pts in (("left ", left), ("right ", right), ("gate mid", 0.5 * (left + right))):
        check_rows(fname, pts, rows, closed, what)
    gate = np.hypot(*(right - left).T)
    bad = np.flatnonzero(gate < 1e-6)
    if len(bad):
        raise TrackError(f"{fname} row {rows[bad[0]]}: the left and right points coincide")
    if len(mid_kept) < MIN_BOUNDARY_ROWS:
        raise TrackError(f"{fname}: need at least {MIN_BOUNDARY_ROWS} gates, got {len(mid_kept)}")
    kind = infer_kind(gate, kind)
    step = check_step(step, fname, kind)
    ahead = np.roll(mid_kept, -1, axis=0) - np.roll(mid_kept, 1, axis=0)
    if not closed:
        ahead[0], ahead[-1] = mid_kept[1] - mid_kept[0], mid_kept[-1] - mid_kept[-2]
    side = ahead[:, 0] * (left - mid_kept)[:, 1] - ahead[:, 1] * (left - mid_kept)[:, 0]
    bad = np.flatnonzero(side <= 0)
    if len(bad):
        raise TrackError(
            f"{fname} row {rows[bad[0]]}: the left point lies right of the driving direction "
            "(are x_left_m/y_left_m and x_right_m/y_right_m swapped, or the rows out of order?)"
        )
    return track_from_boundaries(
        left,
        right,
        closed=closed,
        step=step,
        name=name or display_name(path),
        source=source or fname,
        kind=kind,
        label=fname,
        midpoints=mid_kept,
    )


def _dense(points: np.ndarray, closed: bool, fine: float) -> np.ndarray:
    return geometry.resample_points(points, closed, fine).points


def track_from_boundaries(
    left: np.ndarray,
    right: np.ndarray,
    *,
    closed: bool,
    step: float,
    name: str,
    source: str = "",
    kind: str = "fs",
    label: str | None = None,
    midpoints: np.ndarray | None = None,
    start: np.ndarray | None = None,
    finish: np.ndarray | None = None,
    smoothing: float = 1.0,
) -> Track:
    """Build a Track from two ordered boundary polylines.

    Parameters
    ----------
    left, right : ndarray, shape (m, 2) and (k, 2)
        Boundary points in driving order (cones or digitized points); each side is joined
        by a cubic spline, periodic when ``closed``. [m]
    closed : bool
        Circuit or open course.
    step : float
        Station spacing. [m]
    name, source, kind, label : str
        As for :class:`~lapsim.track.track.Track`.
    midpoints : ndarray, shape (g, 2), optional
        Gate midpoints: the reference line is the spline through them. Without them the
        reference line is centred between the boundary splines (each station moved to the
        middle of its normal's crossings with the two boundaries, twice).
    start, finish : ndarray, shape (2,), optional
        Start line point (closed: where s = 0; open: where the track begins) and finish line
        point (open: where it ends), projected onto the reference line. [m]
    smoothing : float
        Without ``midpoints``: standard deviation of the Gaussian filter applied to the
        centred line after each centring pass, so that kinks in the cone splines (two cones
        close together) do not become curvature spikes; 0 turns it off. The widths are
        measured afterwards, so the boundaries stay on the cone splines. [m]
    """
    label = label or name
    step = check_step(step, label, kind if kind in ("circuit", "fs") else "fs")
    for side in (left, right):
        check_extent(
            label, geometry.polyline_length(np.asarray(side, dtype=float), closed), step, kind
        )
    with building(label, step, kind):
        return _boundaries_track(
            left,
            right,
            closed=closed,
            step=step,
            name=name,
            source=source,
            kind=kind,
            label=label,
            midpoints=midpoints,
            start=start,
            finish=finish,
            smoothing=smoothing,
        )


def _boundaries_track(
    left, right, *, closed, step, name, source, kind, label, midpoints, start, finish, smoothing
) -> Track:
    from scipy.spatial import cKDTree

    left_line = _dense(left, closed, 0.1)
    right_line = _dense(right, closed, 0.1)
    left_tree, right_tree = cKDTree(left_line), cKDTree(right_line)
    if midpoints is None:
        _, j = right_tree.query(left_line[::5])
        ref = _thin(0.5 * (left_line[::5] + right_line[j]), 0.5, closed)
        for _ in range(3):
            res = geometry.resample_points(ref, closed, step)
            n = geometry.left_normal(res.heading)
            d_left = geometry.distance_along_rays(res.points, n, left_line, closed, left_tree)
            d_right = geometry.distance_along_rays(res.points, -n, right_line, closed, right_tree)
            shift = np.nan_to_num(0.5 * (d_left - d_right))
            centred = res.points + shift[:, None] * n
            if smoothing > 0:
                centred = _smooth(centred, smoothing / (res.length / len(centred)), closed)
            ref = _thin(centred, 0.25 * step, closed)
    else:
        ref = midpoints
    spline = geometry.fit_spline(ref, closed)
    total = geometry.knot_arc_length(spline)[-1]
    s0 = _project(spline, total, start) if start is not None else 0.0
    if closed:
        res = geometry.resample_spline(spline, step, True, start=s0 % total)
    else:
        s1 = _project(spline, total, finish) if finish is not None else total
        for what, s in (("start", s0), ("finish", s1)):
            if s < -0.05 or s > total + 0.05:
                raise TrackError(
                    f"{label}: the {what} line lies {min(abs(s), abs(s - total)):.2f} m beyond "
                    "the end of the boundaries; they must reach it"
                )
        s0, s1 = max(s0, 0.0), min(s1, total)
        if s1 <= s0 + step:
            raise TrackError(f"{label}: the finish line is not ahead of the start line")
        res = geometry.resample_spline(spline, step, False, start=s0, end=s1)
    n = geometry.left_normal(res.heading)
    d_left = geometry.distance_along_rays(res.points, n, left_line, closed, left_tree)
    d_right = geometry.distance_along_rays(res.points, -n, right_line, closed, right_tree)
    for side, d in (("left", d_left), ("right", d_right)):
        bad = np.flatnonzero(~np.isfinite(d))
        if len(bad):
            s = res.distance[bad[0]] - s0
            raise TrackError(
                f"{label}: the normal of the reference line does not meet the {side} boundary "
                f"at s = {s % total if closed else s:.1f} m; the boundaries cannot be paired there"
            )
    return Track(
        name=name,
        closed=closed,
        step=step,
        x=res.points[:, 0],
        y=res.points[:, 1],
        width_left=d_left,
        width_right=d_right,
        source=source,
        kind=kind,
        label=label,
    )


def _thin(points: np.ndarray, min_gap: float, closed: bool) -> np.ndarray:
    """Drop points closer than ``min_gap`` [m] to the previously kept one (and, closed, to
    the first one)."""
    keep = [0]
    for i in range(1, len(points)):
        if np.hypot(*(points[i] - points[keep[-1]])) >= min_gap:
            keep.append(i)
    while closed and len(keep) > 4 and np.hypot(*(points[keep[-1]] - points[0])) < min_gap:
        keep.pop()
    return points[keep]


def _project(spline, total: float, point: np.ndarray) -> float:
    """Arc length of the spline point nearest to ``point``. [m]"""
    res = geometry.resample_spline(spline, 0.05, closed=False, start=0.0, end=total)
    rel = np.asarray(point, dtype=float) - res.points
    i = int(np.argmin(np.hypot(*rel.T)))
    along = rel[i, 0] * np.cos(res.heading[i]) + rel[i, 1] * np.sin(res.heading[i])
    return float(res.distance[i] + along)


def _smooth(points: np.ndarray, sigma: float, closed: bool) -> np.ndarray:
    """Gaussian filter along the line (``sigma`` in samples); open lines are extended by
    point reflection at both ends, so the ends stay put and straight lines stay straight."""
    from scipy.ndimage import gaussian_filter1d

    if closed:
        return gaussian_filter1d(points, sigma, axis=0, mode="wrap")
    pad = min(int(4 * sigma) + 1, len(points) - 1)
    head = 2 * points[0] - points[pad:0:-1]
    tail = 2 * points[-1] - points[-2 : -pad - 2 : -1]
    padded = np.vstack([head, points, tail])
    return gaussian_filter1d(padded, sigma, axis=0, mode="nearest")[pad : pad + len(points)]


__all__ = ["read_boundary_points_csv", "track_from_boundaries"]
