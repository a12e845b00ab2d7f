"""``Track``: a reference line with widths to the left and right boundaries.

The reference line is sampled at a uniform step and never repeats its first point; distance,
heading and curvature are derived from a cubic spline through it (periodic when closed), via
:attr:`Track.centerline`. Gates are the segments across the track at each station, from the
left boundary (``lam = 0``) to the right boundary (``lam = 1``).

Validation (in the constructor): at least 4 points, finite numbers, widths > 0, no repeated
consecutive points, no folded boundaries, no left and right boundaries crossing each other
and no part of the track overlapping another (a boundary crossing itself away from a fold);
a course whose reference line crosses itself (figure eight) skips the last two. A boundary
folds where it lies on the inside of a bend tighter than its width (``|kappa| * width >= 1``)
and so runs backwards. Smoothed real centerlines have short curvature spikes where the
boundary runs back by up to a few tens of centimetres; such a fold is reported
as an error only when the boundary runs back by more than ``FOLD_TOLERANCE`` times the width
there (a corner genuinely tighter than the width runs back by a large part of the width);
smaller ones are logged at INFO level with their location, and :func:`find_folds` lists them.
"""

from __future__ import annotations

import logging
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np

from lapsim.errors import TrackError
from lapsim.track import geometry
from lapsim.track.nearby import pairs_within
from lapsim.track.path import Path, check_points

_log = logging.getLogger(__name__)

KINDS = ("circuit", "fs")
DEFAULT_STEP = {"circuit": 2.0, "fs": 0.5}  # [m]
FOLD_TOLERANCE = 0.1  # [-] fraction of the width a boundary may run back before it is an error


@dataclass(frozen=True, slots=True)
class Fold:
    """Where a boundary folds: ``side`` ("left"/"right"), distance ``s`` [m] of the worst
    station, the bend ``radius`` [m] there, that side's ``width`` [m], and ``depth`` [m], how
    far the boundary runs backwards."""

    side: str
    s: float
    radius: float
    width: float
    depth: float


def default_step(kind: str) -> float:
    """Default station spacing for a track kind: 2 m for circuits, 0.5 m for FS courses. [m]"""
    return DEFAULT_STEP[kind]


def _array(values, name: str, label: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrackError(f"{label}: {name} must be an array of numbers ({exc})") from None
    if arr.ndim != 1:
        raise TrackError(f"{label}: {name} must be one-dimensional, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def _fold_runs(track: Track, width, sign, side, spline_cache) -> list[Fold]:
    """Runs of stations where ``sign * kappa * width >= 1``; the depth (how far the boundary
    runs back, the integral of ``sign * kappa * width - 1`` over the run) is integrated on the
    spline at 40 points per station spacing, so it does not depend on the step."""
    curvature, closed = track.curvature, track.closed
    ratio = sign * curvature * width
    if not np.any(ratio >= 1.0):
        return []
    n = len(ratio)
    idx = np.flatnonzero(ratio >= 1.0)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    if closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == n - 1:
        runs = [np.concatenate([runs[-1] - n, runs[0]])] + runs[1:-1]
    if not spline_cache:
        spline_cache.append(geometry.fit_spline(track.centerline.points, closed))
    spline = spline_cache[0]
    knots = spline.x  # chord-length parameter of each station (closed: plus the seam)
    period = knots[-1] if closed else None

    def param(i: int) -> float:  # station index (may wrap when closed) -> spline parameter
        if period is None:
            return knots[min(max(i, 0), n - 1)]
        return knots[i % n] + period * (i // n)

    folds = []
    for run in runs:
        t = np.linspace(param(run[0] - 1), param(run[-1] + 1), 40 * (len(run) + 1) + 1)
        t = np.mod(t, period) if period is not None else t
        d1 = spline(t, 1)
        kappa = geometry.curvature_from_derivatives(d1, spline(t, 2))
        w = np.interp(t, knots[:n], width, period=period)
        excess = np.maximum(sign * kappa * w - 1.0, 0.0) * np.hypot(d1[:, 0], d1[:, 1])
        dt = (param(run[-1] + 1) - param(run[0] - 1)) / (len(t) - 1)
        depth = float(np.sum(0.5 * (excess[1:] + excess[:-1])) * dt)
        worst = run[np.argmax(ratio[run])] % n
        folds.append(
            Fold(
                side,
                float(track.distance[worst]),
                1.0 / abs(curvature[worst]),
                float(width[worst]),
                depth,
            )
        )
    return folds


def _crossings(a: np.ndarray, b: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """All pairs ``(i, j)`` of crossing segments of polylines ``a`` and ``b``, ordered by
    ``i`` then ``j``."""
    a1 = np.roll(a, -1, axis=0) if closed else a[1:]
    b1 = np.roll(b, -1, axis=0) if closed else b[1:]
    a0, b0 = a[: len(a1)], b[: len(b1)]
    la, lb = np.hypot(*(a1 - a0).T), np.hypot(*(b1 - b0).T)
    # segments that cross have midpoints closer than half the sum of their lengths
    radius = 0.5 * (la.max() + lb.max()) + 1e-9
    i, j = pairs_within(0.5 * (a0 + a1), 0.5 * (b0 + b1), radius)

    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    hit = (orient(a0[i], a1[i], b0[j]) * orient(a0[i], a1[i], b1[j]) < 0) & (
        orient(b0[j], b1[j], a0[i]) * orient(b0[j], b1[j], a1[i]) < 0
    )
    return i[hit].astype(int), j[hit].astype(int)


def _apart(s: np.ndarray, i: np.ndarray, j: np.ndarray, length: float, closed: bool, gap: float):
    """Mask of pairs whose stations are more than ``gap`` [m] apart along the line."""
    d = np.abs(s[i] - s[j])
    if closed:
        d = np.minimum(d, length - d)
    return d > gap


@dataclass(frozen=True, slots=True, eq=False)
class Track:
    """A track: reference line in driving order plus widths to each boundary.

    Attributes
    ----------
    name : str
        Display name.
    closed : bool
        A circuit (the last station connects back to the first) or an open course.
    step : float
        Nominal station spacing; the actual one is ``length / n`` (closed). [m]
    x, y : ndarray, shape (n,)
        Reference line, first point not repeated. [m]
    width_left, width_right : ndarray, shape (n,)
        Distance along the normal from the reference line to each boundary, > 0. [m]
    source : str
        One line: where the data came from and its license.
    kind : str
        ``"circuit"`` or ``"fs"`` (Formula Student course).
    label : str, optional (init only)
        What to call the data in error messages (e.g. the file name); default ``name``.
    left_boundary, right_boundary : ndarray, shape (n, 2)
        Boundary points (derived). [m]
    """

    name: str
    closed: bool
    step: float
    x: np.ndarray
    y: np.ndarray
    width_left: np.ndarray
    width_right: np.ndarray
    source: str = ""
    kind: str = "circuit"
    label: InitVar[str | None] = None
    _centerline: Path = field(init=False, repr=False)
    left_boundary: np.ndarray = field(init=False, repr=False)
    right_boundary: np.ndarray = field(init=False, repr=False)

    def __post_init__(self, label: str | None) -> None:
        label = label or self.name
        if self.kind not in KINDS:
            raise TrackError(f"{label}: kind must be one of {KINDS}, got {self.kind!r}")
        if not (np.isfinite(self.step) and self.step > 0):
            raise TrackError(f"{label}: step must be > 0 m, got {self.step}")
        closed = bool(self.closed)
        x, y = _array(self.x, "x", label), _array(self.y, "y", label)
        w_left = _array(self.width_left, "width_left", label)
        w_right = _array(self.width_right, "width_right", label)
        if not (len(x) == len(y) == len(w_left) == len(w_right)):
            raise TrackError(
                f"{label}: x, y, width_left and width_right must have the same length, got "
                f"{len(x)}, {len(y)}, {len(w_left)}, {len(w_right)}"
            )
        points = check_points(x, y, closed, label, min_points=4)
        centerline = Path.from_samples(x, y, closed, label=label)
        s = centerline.distance
        for name, w in (("width_left", w_left), ("width_right", w_right)):
            bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
            if len(bad):
                i = bad[0]
                raise TrackError(f"{label}: {name} must be > 0 m, got {w[i]} at s = {s[i]:.1f} m")
        normal = centerline.normal
        left = points + w_left[:, None] * normal
        right = points - w_right[:, None] * normal
        for arr in (left, right):
            arr.setflags(write=False)
        for name, value in (
            ("closed", closed),
            ("step", float(self.step)),
            ("x", x),
            ("y", y),
            ("width_left", w_left),
            ("width_right", w_right),
            ("_centerline", centerline),
            ("left_boundary", left),
            ("right_boundary", right),
        ):
            object.__setattr__(self, name, value)
        self._check_boundaries(label)

    def _check_boundaries(self, label: str) -> None:
        for fold in find_folds(self):
            where = (
                f"the {fold.side} boundary folds at s = {fold.s:.1f} m: radius {fold.radius:.1f} m "
                f"< width {fold.width:.1f} m"
            )
            if fold.depth > FOLD_TOLERANCE * fold.width:
                raise TrackError(f"{label}: {where} (it runs back {fold.depth:.2f} m)")
            _log.info("%s: %s; tolerated, it runs back only %.3f m", label, where, fold.depth)
        s, length, closed = self.distance, self.length, self.closed
        points = self._centerline.points
        i, j = _crossings(points, points, closed)
        if _apart(s, i, j, length, closed, 2.5 * self.step).any():
            return  # a course that crosses itself (figure eight): boundaries cross by design
        i, j = _crossings(self.left_boundary, self.right_boundary, closed)
        if len(i):
            raise TrackError(
                f"{label}: the left and right boundaries cross each other, the left one at "
                f"s = {s[i[0]]:.1f} m and the right one at s = {s[j[0]]:.1f} m; "
                "the widths are too large for the layout"
            )
        window = 3.0 * float(np.max(self.width))  # a tolerated fold loops back within this
        for side, line in (("left", self.left_boundary), ("right", self.right_boundary)):
            i, j = _crossings(line, line, closed)
            far = _apart(s, i, j, length, closed, window)
            if far.any():
                a, b = sorted((s[i[far][0]], s[j[far][0]]))
                raise TrackError(
                    f"{label}: the {side} boundary crosses itself: the track at s = {a:.1f} m "
                    f"and at s = {b:.1f} m overlaps; the widths are too large for the layout"
                )

    # --- derived quantities ---------------------------------------------------------------
    @property
    def centerline(self) -> Path:
        """The reference line as a :class:`Path` (computed once)."""
        return self._centerline

    @property
    def distance(self) -> np.ndarray:
        """Distance of each station from the start. [m]"""
        return self._centerline.distance

    @property
    def length(self) -> float:
        """Length of the reference line (closed: including the closing segment). [m]"""
        return self._centerline.length

    @property
    def heading(self) -> np.ndarray:
        """Heading of the reference line, unwrapped. [rad]"""
        heading = self._centerline.heading
        assert heading is not None  # set by Path.__post_init__
        return heading

    @property
    def curvature(self) -> np.ndarray:
        """Curvature of the reference line, > 0 for left turns. [1/m]"""
        return self._centerline.curvature

    @property
    def normal(self) -> np.ndarray:
        """Unit left normals of the reference line, ``(n, 2)``. [-]"""
        return self._centerline.normal

    @property
    def width(self) -> np.ndarray:
        """Total width, left plus right. [m]"""
        return self.width_left + self.width_right

    @property
    def gate_left(self) -> np.ndarray:
        """Left end of each gate (= ``left_boundary``), ``(n, 2)``. [m]"""
        return self.left_boundary

    @property
    def gate_right(self) -> np.ndarray:
        """Right end of each gate (= ``right_boundary``), ``(n, 2)``. [m]"""
        return self.right_boundary

    def __len__(self) -> int:
        return len(self.x)

    # --- lines across the gates ------------------------------------------------------------
    def gate_point(self, lam) -> np.ndarray:
        """Points ``left + lam * (right - left)`` across each gate.

        Parameters
        ----------
        lam : float or ndarray, shape (n,)
            0 on the left boundary, 1 on the right, 0.5 mid-gate. [-]

        Returns
        -------
        ndarray, shape (n, 2)
            [m]
        """
        lam = np.asarray(lam, dtype=float)
        if lam.ndim == 0:
            lam = np.full(len(self), float(lam))
        if lam.shape != (len(self),):
            raise TrackError(
                f"{self.name}: lam must be a scalar or {len(self)} values, got shape {lam.shape}"
            )
        bad = np.flatnonzero(~((lam >= 0.0) & (lam <= 1.0)))
        if len(bad):
            i = bad[0]
            raise TrackError(
                f"{self.name}: lam must be in [0, 1], got {lam[i]} at s = {self.distance[i]:.1f} m"
            )
        return self.left_boundary + lam[:, None] * (self.right_boundary - self.left_boundary)

    def line(self, lam, step: float | None = None) -> Path:
        """The line through the gate points at ``lam`` (periodic spline when closed),
        resampled at ``step`` (default: the track's step). [m]"""
        points = self.gate_point(lam)
        return Path.from_points(points[:, 0], points[:, 1], self.closed, step or self.step)

    def line_from_xy(self, x, y, step: float | None = None) -> Path:
        """A line given by points (e.g. a race line from a file), fitted and resampled like
        the track (same ``closed``, default step). [m]"""
        return Path.from_points(x, y, self.closed, step or self.step)

    # --- transformed copies -----------------------------------------------------------------
    def _with(self, **changes) -> Track:
        values: dict[str, Any] = dict(
            name=self.name,
            closed=self.closed,
            step=self.step,
            x=self.x,
            y=self.y,
            width_left=self.width_left,
            width_right=self.width_right,
            source=self.source,
            kind=self.kind,
        )
        values.update(changes)
        return Track(**values)

    def resampled(self, step: float, start: float = 0.0) -> Track:
        """The same track resampled at ``step`` [m], starting ``start`` [m] further on
        (closed tracks only for a non-zero start)."""
        return self._resampled(step, start, step)

    def _resampled(self, step: float, start: float, nominal_step: float) -> Track:
        if start and not self.closed:
            raise TrackError(f"{self.name}: only a closed track can start elsewhere")
        spline = geometry.fit_spline(self._centerline.points, self.closed)
        res = geometry.resample_spline(spline, step, self.closed, start=start)
        period = res.length if self.closed else None
        w_left = np.interp(res.distance, res.knot_distance, self.width_left, period=period)
        w_right = np.interp(res.distance, res.knot_distance, self.width_right, period=period)
        return self._with(
            x=res.points[:, 0],
            y=res.points[:, 1],
            width_left=w_left,
            width_right=w_right,
            step=nominal_step,
        )

    def shifted_start(self, distance: float) -> Track:
        """The same closed circuit starting ``distance`` [m] further on (either direction).

        A whole number of station spacings only rotates the arrays; otherwise the reference
        line is resampled from its spline with the same number of stations.
        """
        if not self.closed:
            raise TrackError(f"{self.name}: shifted_start needs a closed track")
        n = len(self)
        shift = float(distance) % self.length
        spacing = self.length / n
        k = shift / spacing
        if abs(k - round(k)) < 1e-9:
            r = int(round(k)) % n
            return self._with(
                **{
                    a: np.roll(getattr(self, a), -r)
                    for a in ("x", "y", "width_left", "width_right")
                }
            )
        spline = geometry.fit_spline(self._centerline.points, True)
        total = geometry.knot_arc_length(spline)[-1]
        return self._resampled(total / n, shift * total / self.length, self.step)

    def mirrored(self) -> Track:
        """Mirror image (y -> -y): same driving order, left and right widths swapped,
        curvature of opposite sign."""
        return self._with(
            y=-self.y,
            width_left=self.width_right,
            width_right=self.width_left,
            name=f"{self.name} (mirrored)",
        )


def find_folds(track: Track) -> list[Fold]:
    """Every place where a boundary of ``track`` folds (see the module docstring).

    Returns
    -------
    list of Fold
        Including those small enough to be tolerated by the constructor.
    """
    cache: list = []
    return _fold_runs(track, track.width_left, 1.0, "left", cache) + _fold_runs(
        track, track.width_right, -1.0, "right", cache
    )
