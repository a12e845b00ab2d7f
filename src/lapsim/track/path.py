"""A driven line: points in driving order with distance, heading and curvature.

``Path`` is what the simulator reads (``distance``, ``segment_length``, ``curvature``, ``x``,
``y``, ``closed``, ``length``). Build it with :meth:`Path.from_points` (spline fit through
possibly sparse points, resampled at a uniform step), :meth:`Path.from_samples` (spline fit
through points that are already the stations) or :meth:`Path.from_arrays` (caller-supplied
curvature, e.g. an analytic circle).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lapsim.errors import TrackError
from lapsim.track import geometry

_MIN_SEGMENT = 1e-6  # [m] consecutive points closer than this count as repeated


def _frozen(values, name: str, label: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrackError(f"{label}: {name} must be an array of numbers ({exc})") from None
    if arr.ndim != 1:
        raise TrackError(f"{label}: {name} must be one-dimensional, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def check_points(x, y, closed: bool, label: str, min_points: int = 2) -> np.ndarray:
    """Validate a polyline and return it as ``(n, 2)``; errors name the 1-based point number.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Coordinates in driving order. [m]
    closed : bool
        Whether the closing segment (last back to first) is part of the line.
    label : str
        What to call the data in error messages (a file name, ``"path"``).
    min_points : int
        Fewest points accepted.
    """
    x = _frozen(x, "x", label)
    y = _frozen(y, "y", label)
    if x.shape != y.shape:
        raise TrackError(f"{label}: x and y must have the same length, got {len(x)} and {len(y)}")
    if len(x) < min_points:
        raise TrackError(f"{label}: need at least {min_points} points, got {len(x)}")
    bad = np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))
    if len(bad):
        i = bad[0]
        raise TrackError(f"{label} point {i + 1}: x, y must be finite, got ({x[i]}, {y[i]})")
    points = np.column_stack([x, y])
    seg = geometry.segment_lengths(points, closed)
    short = np.flatnonzero(seg < _MIN_SEGMENT)
    if len(short):
        i = short[0]
        j = (i + 1) % len(x)
        raise TrackError(
            f"{label} points {i + 1} and {j + 1}: repeated consecutive point "
            f"({x[i]:.6g}, {y[i]:.6g}); consecutive points must be >= {_MIN_SEGMENT:g} m apart"
        )
    return points


def relabel(exc: Exception, label: str) -> TrackError:
    """``exc`` as a TrackError whose message starts with ``label`` (a file name), replacing a
    generic ``path``/``fit_spline``/``resampling`` start: errors raised deep in the geometry
    do not know the file, the code that loads it does.

    >>> str(relabel(TrackError("path points 1 and 2: repeated"), "line.csv"))
    'line.csv: points 1 and 2: repeated'
    """
    text = str(exc)
    if label and text.startswith(label):
        return TrackError(text)
    for generic in ("path: ", "path ", "fit_spline: "):
        if text.startswith(generic):
            text = text[len(generic) :]
            break
    return TrackError(f"{label}: {text}" if label else text)


@dataclass(frozen=True, slots=True, eq=False)
class Path:
    """A line in driving order; closed paths never repeat their first point.

    Attributes
    ----------
    x, y : ndarray, shape (n,)
        Points. [m]
    curvature : ndarray, shape (n,)
        Signed curvature, > 0 for left turns. [1/m]
    closed : bool
        Whether the path returns to its start (segment ``n - 1`` goes back to point 0).
    heading : ndarray, shape (n,)
        Tangent angle from +x, counter-clockwise, unwrapped; estimated from the chords when
        not given. [rad]
    distance : ndarray, shape (n,)
        Distance along the path from point 0 (derived: cumulative ``segment_length``). [m]
    segment_length : ndarray, shape (n,) closed or (n - 1,) open
        Length of the segment from point ``i`` to ``(i + 1) % n`` (derived): the chord,
        bent into a circular arc of the mean curvature of its two ends, so it is exact for
        circles and within ~1e-9 of the spline's arc length for resampled paths. [m]
    length : float
        Total length, including the closing segment of a closed path (derived). [m]
    """

    x: np.ndarray
    y: np.ndarray
    curvature: np.ndarray
    closed: bool
    heading: np.ndarray | None = None
    distance: np.ndarray = field(init=False, repr=False)
    segment_length: np.ndarray = field(init=False, repr=False)
    length: float = field(init=False)

    def __post_init__(self) -> None:
        label = "path"
        points = check_points(self.x, self.y, bool(self.closed), label, 3 if self.closed else 2)
        n = len(points)
        kappa = _frozen(self.curvature, "curvature", label)
        if kappa.shape != (n,) or not np.all(np.isfinite(kappa)):
            raise TrackError(
                f"{label}: curvature must be {n} finite numbers, got shape {kappa.shape}"
            )
        seg = _arc_lengths(points, kappa, bool(self.closed))
        if self.heading is None:
            nxt = np.roll(points, -1, axis=0) - points
            prev = points - np.roll(points, 1, axis=0)
            if not self.closed:
                nxt[-1] = prev[-1]
                prev[0] = nxt[0]
            chords = nxt / np.hypot(*nxt.T)[:, None] + prev / np.hypot(*prev.T)[:, None]
            heading = geometry.heading_from_derivative(chords)
        else:
            heading = self.heading
        heading = _frozen(heading, "heading", label)
        if heading.shape != (n,):
            raise TrackError(f"{label}: heading must have {n} values, got shape {heading.shape}")
        distance = np.concatenate([[0.0], np.cumsum(seg[: n - 1])])
        distance.setflags(write=False)
        seg.setflags(write=False)
        for name, value in (
            ("x", points[:, 0].copy()),
            ("y", points[:, 1].copy()),
            ("closed", bool(self.closed)),
            ("curvature", kappa),
            ("heading", heading),
            ("distance", distance),
            ("segment_length", seg),
            ("length", float(seg.sum())),
        ):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_points(cls, x, y, closed: bool, step: float, *, label: str = "path") -> Path:
        """Fit a cubic spline through (possibly sparse) points and resample it uniformly.

        Parameters
        ----------
        x, y : array_like, shape (m,)
            Points in driving order; a closed path may repeat its first point at the end
            (it is dropped). [m]
        closed : bool
            Periodic spline (C2 at the seam) if True; otherwise the path runs exactly from
            the first to the last point.
        step : float
            Wanted spacing, > 0; the actual spacing is ``length / round(length / step)``. [m]
        label : str
            What to call the points in error messages (e.g. a file name).

        Examples
        --------
        >>> t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        >>> p = Path.from_points(10 * np.cos(t), 10 * np.sin(t), closed=True, step=0.5)
        >>> round(p.length, 3), round(float(p.curvature.mean()), 4)
        (62.832, 0.1)
        """
        if not np.isfinite(step) or step <= 0:
            raise TrackError(f"{label}: step must be > 0 m, got {step}")
        points = _drop_closing_duplicate(check_points(x, y, False, label, 2), closed)
        if closed:
            check_points(points[:, 0], points[:, 1], True, label, 3)
        try:
            res = geometry.resample_points(points, closed, step)
            return cls(res.points[:, 0], res.points[:, 1], res.curvature, closed, res.heading)
        except TrackError as exc:
            raise relabel(exc, label) from None

    @classmethod
    def from_samples(cls, x, y, closed: bool, *, label: str = "path") -> Path:
        """Path through points that are already the stations (no resampling).

        Heading and curvature come from a cubic spline through the points (periodic when
        closed), evaluated at the points themselves. [m]
        """
        points = check_points(x, y, closed, label, 4 if closed else 2)
        try:
            spline = geometry.fit_spline(points, closed)
            t = spline.x[: len(points)]
            _, heading, kappa = geometry.sample_spline(spline, t)
            return cls(points[:, 0], points[:, 1], kappa, closed, heading)
        except TrackError as exc:
            raise relabel(exc, label) from None

    @classmethod
    def from_arrays(cls, x, y, curvature, closed: bool) -> Path:
        """Path from already-sampled points and caller-supplied curvature [m, m, 1/m]."""
        return cls(x, y, curvature, closed)

    @property
    def points(self) -> np.ndarray:
        """Points as an ``(n, 2)`` array. [m]"""
        return np.column_stack([self.x, self.y])

    @property
    def normal(self) -> np.ndarray:
        """Unit left normals (heading + 90 deg), ``(n, 2)``. [-]"""
        assert self.heading is not None  # set by __post_init__
        return geometry.left_normal(self.heading)

    def __len__(self) -> int:
        return len(self.x)


def _arc_lengths(points: np.ndarray, kappa: np.ndarray, closed: bool) -> np.ndarray:
    """Segment chords corrected to circular-arc length ``c asin(u) / u``, ``u = c |kappa| / 2``."""
    chord = geometry.segment_lengths(points, closed)
    k_end = np.roll(kappa, -1) if closed else kappa[1:]
    u = np.minimum(0.25 * chord * np.abs(kappa[: len(chord)] + k_end[: len(chord)]), 1.0)
    safe = np.where(u > 1e-4, u, 1.0)
    return chord * np.where(u > 1e-4, np.arcsin(safe) / safe, 1.0 + u * u / 6.0)


def _drop_closing_duplicate(points: np.ndarray, closed: bool) -> np.ndarray:
    if closed and len(points) > 1 and np.hypot(*(points[-1] - points[0])) < _MIN_SEGMENT:
        return points[:-1]
    return points
