"""Where points lie on a track, and whether a line to drive stays on it and runs the course.

:func:`place_points` projects points onto the reference line: the distance ``s`` of each foot
point along the track, the lateral offset (left positive) and how far the point lies outside
the boundaries. :func:`check_line` refuses a line that leaves the track by more than a small
tolerance (naming the first point off and by how much), and a line that does not run the
whole course once in the driving direction (three points near the start, a line of another
track, a line driven backwards).

>>> import numpy as np
>>> from lapsim.track.track import Track
>>> t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
>>> ring = Track("ring", True, 1.0, 50 * np.cos(t), 50 * np.sin(t), np.full(200, 4.0),
...              np.full(200, 4.0))
>>> place = place_points(ring, np.array([[50.0, 0.0], [0.0, 57.0]]))
>>> [round(float(v), 2) for v in place.outside]
[0.0, 3.0]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lapsim.errors import TrackError
from lapsim.track.nearby import nearest_point

if TYPE_CHECKING:
    from lapsim.track.track import Track

#: How far beyond the boundaries a line point may lie before the line is refused: this many
#: metres, or this share of the track's width there if that is more (real racing lines cut
#: the inside of tight corners by up to a metre on a 17 m wide circuit). [m], [-]
LINE_TOLERANCE = 0.5
LINE_TOLERANCE_SHARE = 0.1
#: A line must go round a closed track once: its progress within this share of the length. [-]
PROGRESS_TOLERANCE = 0.1


@dataclass(frozen=True, slots=True, eq=False)
class Placement:
    """Points placed on a track (one value per point).

    Attributes
    ----------
    s : ndarray
        Distance along the reference line of the foot point. [m]
    offset : ndarray
        Lateral offset from the reference line, positive to the left. [m]
    outside : ndarray
        Distance beyond the nearer boundary (or beyond an open track's ends); 0 on the track. [m]
    side : ndarray of str
        ``"left"``, ``"right"``, ``"start"``, ``"end"`` or ``""`` (on the track).
    width : ndarray
        Track width (left plus right) at the foot point. [m]
    """

    s: np.ndarray
    offset: np.ndarray
    outside: np.ndarray
    side: np.ndarray
    width: np.ndarray


def place_points(track: Track, points) -> Placement:
    """Project ``points`` (``(m, 2)``, [m]) onto the track's reference line (see the module)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    ref = track.centerline.points
    n = len(ref)
    closed = track.closed
    seg_end = np.roll(ref, -1, axis=0)
    n_seg = n if closed else n - 1
    nearest = nearest_point(ref, pts)
    best = None
    for j in (nearest - 1, nearest):  # the segments before and after the nearest station
        j = np.mod(j, n) if closed else np.clip(j, 0, n_seg - 1)
        a, b = ref[j], seg_end[j] if closed else ref[np.minimum(j + 1, n - 1)]
        ab = b - a
        length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
        u_raw = np.einsum("ij,ij->i", pts - a, ab) / length2
        u = np.clip(u_raw, 0.0, 1.0)
        foot = a + u[:, None] * ab
        dist = np.hypot(*(pts - foot).T)
        cand = (j, u_raw, u, dist, ab)
        if best is None:
            best = cand
        else:
            take = dist < best[3]
            best = tuple(
                np.where(take[:, None] if c.ndim == 2 else take, c, o)
                for c, o in zip(cand, best, strict=True)
            )
    assert best is not None  # the loop ran
    j, u_raw, u, _, ab = best
    a = ref[j]
    cross = ab[:, 0] * (pts - a)[:, 1] - ab[:, 1] * (pts - a)[:, 0]
    offset = cross / np.maximum(np.hypot(*ab.T), 1e-9)
    k = (j + 1) % n
    w_left = (1 - u) * track.width_left[j] + u * track.width_left[k]
    w_right = (1 - u) * track.width_right[j] + u * track.width_right[k]
    seg = np.hypot(*ab.T)
    s = track.distance[j] + u * seg
    lateral_left = np.maximum(offset - w_left, 0.0)
    lateral_right = np.maximum(-offset - w_right, 0.0)
    lateral = np.maximum(lateral_left, lateral_right)
    beyond = np.zeros(len(pts))
    side = np.where(lateral_left > 0, "left", np.where(lateral_right > 0, "right", ""))
    if not closed:
        before = (j == 0) & (u_raw < 0)
        after = (j == n_seg - 1) & (u_raw > 1)
        beyond = np.where(before, -u_raw * seg, np.where(after, (u_raw - 1) * seg, 0.0))
        side = np.where(before & (beyond > lateral), "start", side)
        side = np.where(after & (beyond > lateral), "end", side)
    outside = np.hypot(lateral, beyond)
    return Placement(s=s, offset=offset, outside=outside, side=side, width=w_left + w_right)


def _first_off(place: Placement, tolerance: float) -> tuple[int, float] | None:
    """Index of the first point beyond its tolerance, and that tolerance; None if none."""
    allowed = np.maximum(tolerance, LINE_TOLERANCE_SHARE * place.width)
    off = np.flatnonzero(place.outside > allowed)
    return (int(off[0]), float(allowed[off[0]])) if off.size else None


def _off_message(place: Placement, i: int, where: str, x: float, y: float, tol: float) -> str:
    side = str(place.side[i])
    if side in ("left", "right"):
        what = f"beyond the {side} boundary at s = {place.s[i]:.1f} m"
    elif side:
        what = f"beyond the {side} of the course"
    else:
        what = f"at s = {place.s[i]:.1f} m"
    return (
        f"{where} at ({x:.2f}, {y:.2f}) is {place.outside[i]:.2f} m outside the track "
        f"({what}); a line may leave the boundaries by at most {tol:.2g} m there"
    )


def check_line(
    track: Track,
    points,
    path_points=None,
    *,
    label: str = "line",
    tolerance: float = LINE_TOLERANCE,
) -> None:
    """Refuse a line that leaves ``track`` or does not run the whole course once.

    Parameters
    ----------
    track : Track
        The track the line is driven on.
    points : array_like, shape (m, 2)
        The line's points as given (named "point i", 1-based, in messages). [m]
    path_points : array_like, shape (k, 2), optional
        The line as it will be driven (the spline through ``points``, resampled); checked
        too, so that a line whose spline swings off the track between two points is refused.
        Default: ``points``. [m]
    label : str
        What to call the line in messages (a file name).
    tolerance : float
        How far beyond the boundaries a point may lie, at least (see
        :data:`LINE_TOLERANCE_SHARE`). [m]

    Raises
    ------
    TrackError
        Naming the first point off the track, its position and the distance off; or saying
        how much of the course the line covers.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    place = place_points(track, pts)
    first = _first_off(place, tolerance)
    if first is not None:
        i, tol = first
        x, y = pts[i]
        message = _off_message(place, i, f"point {i + 1}", x, y, tol)
        raise TrackError(f"{label}: {message}")
    _check_progress(track, place.s, label)
    if path_points is None:
        return _check_gaps(track, place.s, label)
    driven = np.asarray(path_points, dtype=float).reshape(-1, 2)
    place_d = place_points(track, driven)
    first = _first_off(place_d, tolerance)
    if first is not None:
        i, tol = first
        loop = np.vstack([pts, pts[:1]]) if track.closed else pts
        chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(loop, axis=0).T))])
        share = i / max(len(driven) - (0 if track.closed else 1), 1)
        k = np.searchsorted(chord, share * chord[-1], side="right") - 1
        k = int(np.clip(k, 0, len(pts) - 1))
        nxt = (k + 1) % len(pts) if track.closed else min(k + 1, len(pts) - 1)
        where = f"the spline between points {k + 1} and {nxt + 1}"
        x, y = driven[i]
        raise TrackError(f"{label}: " + _off_message(place_d, i, where, x, y, tol))
    _check_gaps(track, place_d.s, label)


def _expected(track: Track) -> str:
    return "once round the track" if track.closed else "from the start to the finish"


def _check_progress(track: Track, s: np.ndarray, label: str) -> None:
    """The line must advance by one track length (closed) or from start to finish (open)."""
    length = float(track.length)
    if track.closed:
        ds = np.diff(np.append(s, s[:1]))
        ds = (ds + 0.5 * length) % length - 0.5 * length  # each step the short way round
        progress = float(ds.sum())
    else:
        progress = float(s[-1] - s[0])
    expected = _expected(track)
    if progress < -(1 - PROGRESS_TOLERANCE) * length:
        raise TrackError(
            f"{label}: the line runs the track backwards; it must run {expected} "
            "in the driving direction"
        )
    if track.closed and progress > (1 + PROGRESS_TOLERANCE) * length:
        raise TrackError(
            f"{label}: the line goes round the track {progress / length:.0f} times; "
            f"it must run {expected}"
        )
    if abs(progress - length) > PROGRESS_TOLERANCE * length:
        order = np.sort(s)
        if track.closed:
            gaps = np.diff(np.append(order, order[0] + length))
            g = int(np.argmax(gaps))
            covered = length - float(gaps[g])
            first, last = float(order[(g + 1) % len(order)]), float(order[g])
        else:
            covered = float(order[-1] - order[0])
            first, last = float(order[0]), float(order[-1])
        raise TrackError(
            f"{label}: the line does not run the whole course: it covers {covered:.0f} m of the "
            f"track's {length:.0f} m (s = {first:.1f} m to {last:.1f} m); a line must run "
            f"{expected}"
        )


def _check_gaps(track: Track, s: np.ndarray, label: str) -> None:
    """No stretch of the track longer than a few widths may be skipped."""
    length = float(track.length)
    gap_max = max(10.0 * float(track.step), 4.0 * float(np.max(track.width)))
    order = np.sort(s)
    if track.closed:
        gaps = np.diff(np.append(order, order[0] + length))
    else:
        gaps = np.diff(np.concatenate([[0.0], order, [length]]))
    g = int(np.argmax(gaps))
    if gaps[g] > gap_max:
        if track.closed:
            start = float(order[g])
        else:
            start = 0.0 if g == 0 else float(order[g - 1])
        raise TrackError(
            f"{label}: the line skips {gaps[g]:.0f} m of the track after s = {start:.1f} m; "
            f"a line must run {_expected(track)}"
        )


__all__ = ["LINE_TOLERANCE", "Placement", "check_line", "place_points"]
