"""Readers for track files: centerline + widths CSV (paired boundary points CSV:
:mod:`lapsim.io.boundary_files`), and the checks both share.

Formats (metres; see ``docs/conventions.md``):

- centerline + widths: ``x_m,y_m,w_tr_right_m,w_tr_left_m`` (note: right width first), with or
  without one header line, which may start with ``#`` (TUM racetrack-database) or be plain
  (EPFL ``x,y,right_width,left_width``). A header naming ``left``/``right`` columns is used to
  find them; otherwise the order above is assumed.
- boundary points: ``x_left_m,y_left_m,x_right_m,y_right_m``, one gate (pair of boundary
  points) per row, in driving order.

Both take ``closed=None`` to decide from the data: closed when the gap from the last point to
the first is under 3 times the median spacing (a repeated first point is dropped). Errors are
:class:`~lapsim.errors.TrackError` naming the file and the 1-based line number.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path as FilePath

import numpy as np

from lapsim.errors import TrackError
from lapsim.io.text import (
    MAX_TABLE_BYTES,
    check_row_count,
    number_hint,
    parse_number,
    read_text_file,
)
from lapsim.track import geometry
from lapsim.track.path import check_points, relabel
from lapsim.track.track import Track, default_step

CENTERLINE_COLUMNS = ("x_m", "y_m", "w_tr_right_m", "w_tr_left_m")
BOUNDARY_COLUMNS = ("x_left_m", "y_left_m", "x_right_m", "y_right_m")
FS_WIDTH_LIMIT = 6.0  # [m] a file whose median total width is below this is an FS course

#: Largest coordinate read from a file, in metres from the origin (UTM northings fit). [m]
MAX_COORDINATE = 1e8
#: Widest half-width (reference line to one boundary) read from a file. [m]
MAX_WIDTH = 100.0
#: Longest track built (the Nordschleife is 20.8 km). [m]
MAX_TRACK_LENGTH = 100e3
#: Most stations a track is resampled into, and fewest. [-]
MAX_STATIONS = 500_000
MIN_STATIONS = 10
#: Largest step, as a multiple of the default step of the track's kind (20 m on a circuit,
#: 5 m on a Formula Student course): coarser, the stations cut the corners. [-]
MAX_STEP_FACTOR = 10.0
#: Fewest rows of a centerline file and of a boundary-points file (see docs/conventions.md).
MIN_CENTERLINE_ROWS = 4
MIN_BOUNDARY_ROWS = 6


def read_text(path: str | os.PathLike) -> tuple[str, str]:
    """Return ``(file name, text)`` of a track file; a missing, unreadable, too large, binary
    or non-UTF-8 file is a TrackError naming it."""
    return read_text_file(path, max_bytes=MAX_TABLE_BYTES, kind="track file")


def _is_header(tokens: list[str]) -> bool:
    """A first line is a header when none of its fields is a number and one starts with a
    letter (``x_m,y_m,...``); ``nan,0,1,1`` is a data row with a bad value, not a header."""
    return all(parse_number(t) is None for t in tokens) and any(t[:1].isalpha() for t in tokens)


def _short(token: str) -> str:
    text = repr(token)
    return text if len(text) <= 40 else text[:37] + "..."


def check_step(step, label: str, kind: str) -> float:
    """The station spacing to use: the default of ``kind`` for None, else a finite number
    > 0 (a TrackError naming ``label`` otherwise). [m]"""
    if step is None:
        return default_step(kind)
    if isinstance(step, bool) or not isinstance(step, (int, float, np.integer, np.floating)):
        raise TrackError(f"{label}: step must be a number of metres > 0, got {step!r}")
    value = float(step)
    if not (np.isfinite(value) and value > 0):
        raise TrackError(f"{label}: step must be a finite number of metres > 0, got {step!r}")
    return value


def check_extent(label: str, length: float, step: float, kind: str) -> None:
    """Refuse a track too long to be real, or a step that gives too many or too few stations.

    ``length`` is the length of the track's points joined by straight lines. [m]
    """
    if not (np.isfinite(length) and length <= MAX_TRACK_LENGTH):
        raise TrackError(
            f"{label}: the track is {length:.4g} m long, more than the "
            f"{MAX_TRACK_LENGTH / 1e3:g} km lapsim accepts; are the coordinates in metres?"
        )
    stations = length / step
    kind = kind if kind in ("circuit", "fs") else "circuit"
    largest = min(MAX_STEP_FACTOR * default_step(kind), length / MIN_STATIONS)
    if step > largest:
        why = (
            f"a track needs at least {MIN_STATIONS} stations"
            if step > length / MIN_STATIONS
            else "coarser stations cut its corners"
        )
        raise TrackError(
            f"{label}: a step of {step:g} m is too large for this track ({length:.0f} m long; "
            f"{why}): use at most {largest:.3g} m (the default is {default_step(kind):g} m)"
        )
    if stations > MAX_STATIONS:
        raise TrackError(
            f"{label}: a step of {step:g} m gives {stations:.3g} stations on this {length:.0f} m "
            f"track, more than {MAX_STATIONS}; use a step of at least "
            f"{length / MAX_STATIONS:.2g} m"
        )


@contextmanager
def building(label: str, step: float, kind: str) -> Iterator[None]:
    """Errors raised while a track is built name ``label``; a track that fails at a step
    coarser than the default is told that the step is too large for its corners."""
    try:
        yield
    except TrackError as exc:
        err = relabel(exc, label)
        default = default_step(kind)
        if step > 1.5 * default:
            reason = str(err).removeprefix(f"{label}: ")
            raise TrackError(
                f"{label}: a step of {step:g} m is too large for this track's corners: at that "
                f"step {reason}; use a smaller step (the default is {default:g} m)"
            ) from None
        raise err from None


def _column_order(header: list[str] | None, columns: tuple[str, ...]) -> list[int]:
    """Indices of ``columns`` in ``header`` when it names them all, else 0, 1, 2, ..."""
    default = list(range(len(columns)))
    if not header:
        return default
    names = [h.strip().lstrip("#").strip().lower() for h in header]
    wanted: list[Callable[..., bool]]
    if columns == CENTERLINE_COLUMNS:
        wanted = [
            lambda h: h in ("x", "x_m"),
            lambda h: h in ("y", "y_m"),
            lambda h: "right" in h,
            lambda h: "left" in h,
        ]
    else:
        wanted = [lambda h, c=c: h == c or h == c.removesuffix("_m") for c in columns]
    found = [[i for i, h in enumerate(names) if match(h)] for match in wanted]
    if all(len(f) == 1 for f in found) and len({f[0] for f in found}) == len(columns):
        return [f[0] for f in found]
    return default


def read_table(
    name: str, text: str, columns: tuple[str, ...], min_rows: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Parse a numeric CSV table with an optional header line.

    Parameters
    ----------
    name : str
        File name, for messages.
    text : str
        File content.
    columns : tuple of str
        Column names wanted, in the default order (used in messages).
    min_rows : int
        Fewest data rows accepted.

    Returns
    -------
    values : ndarray, shape (m, len(columns))
        Finite numbers within :data:`MAX_COORDINATE`.
    rows : ndarray of int, shape (m,)
        1-based line number of each row in the file.

    Raises
    ------
    TrackError
        Naming the file, the line and the column: a value that is not a plain finite number
        (``1_000``, ``nan``, ``abc``), a row with a different number of values than the first
        one, too few or too many rows.
    """
    check_row_count(text, name)
    header: list[str] | None = None
    values: list[list[float]] = []
    rows: list[int] = []
    order: list[int] | None = None
    count: int | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        tokens = [t.strip() for t in line.split(",")]
        if line.startswith("#") or (not values and header is None and _is_header(tokens)):
            if not values and header is None:
                header = [t.lstrip("#").strip() for t in line.lstrip("#").split(",")]
            continue
        if order is None:
            order = _column_order(header, columns)
            count = len(tokens)
        if len(tokens) <= max(order):
            raise TrackError(
                f"{name} row {lineno}: expected {max(order) + 1} values "
                f"({', '.join(columns)}), got {len(tokens)}"
            )
        if len(tokens) != count:
            raise TrackError(
                f"{name} row {lineno}: {len(tokens)} values, but the first data row has "
                f"{count}; every row needs the same columns ({', '.join(columns)})"
            )
        row = []
        for col, idx in zip(columns, order, strict=True):
            token = tokens[idx]
            if token == "":
                raise TrackError(f"{name} row {lineno}: {col} is missing")
            value = parse_number(token)
            if value is None and token.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                raise TrackError(
                    f"{name} row {lineno}: {col} must be a finite number, got {token!r}"
                )
            if value is None:
                raise TrackError(
                    f"{name} row {lineno}: {col} must be a number, got {_short(token)}"
                    f"{number_hint(token)}"
                )
            if not abs(value) <= MAX_COORDINATE:
                raise TrackError(
                    f"{name} row {lineno}: {col} = {token} is out of range; values must be "
                    f"within +-{MAX_COORDINATE:g} m"
                )
            row.append(value)
        values.append(row)
        rows.append(lineno)
    if not values:
        raise TrackError(f"{name}: no data rows found (expected columns {', '.join(columns)})")
    if len(values) < min_rows:
        raise TrackError(
            f"{name}: need at least {min_rows} data rows ({', '.join(columns)}), got {len(values)}"
        )
    return np.array(values, dtype=float), np.array(rows, dtype=int)


def decide_closed(points: np.ndarray, closed: bool | None) -> tuple[np.ndarray, bool]:
    """Apply the closing rule; returns the points (a repeated first point dropped) and closed.

    ``closed=None``: closed when the gap from the last point to the first is under 3 times
    the median spacing of consecutive points.
    """
    repeated = len(points) > 1 and np.hypot(*(points[-1] - points[0])) < 1e-6
    if closed is None:
        spacing = geometry.segment_lengths(points, closed=False)
        gap = np.hypot(*(points[-1] - points[0]))
        closed = bool(len(points) > 3 and gap < 3.0 * np.median(spacing))
    if closed and repeated:
        points = points[:-1]
    return points, bool(closed)


def check_rows(
    name: str, points: np.ndarray, rows: np.ndarray, closed: bool, what: str = ""
) -> None:
    """Check a file's points (``what``: which of them, in the message): at least
    :data:`MIN_CENTERLINE_ROWS`, no two consecutive alike; each error names the file ``name``
    and the 1-based lines of ``rows``."""
    if len(points) < MIN_CENTERLINE_ROWS:
        raise TrackError(f"{name}: need at least {MIN_CENTERLINE_ROWS} points, got {len(points)}")
    seg = geometry.segment_lengths(points, closed)
    bad = np.flatnonzero(seg < 1e-6)
    if len(bad):
        i = bad[0]
        j = (i + 1) % len(points)
        raise TrackError(
            f"{name} rows {rows[i]} and {rows[j]}: repeated consecutive {what}point "
            f"({points[i, 0]:.6g}, {points[i, 1]:.6g}); consecutive points must differ"
        )


def infer_kind(total_width: np.ndarray, kind: str | None) -> str:
    """``kind``, else ``"fs"`` when the median total width is under :data:`FS_WIDTH_LIMIT`,
    else ``"circuit"``."""
    if kind is not None:
        return kind
    return "fs" if float(np.median(total_width)) < FS_WIDTH_LIMIT else "circuit"


def read_centerline_csv(
    path: str | os.PathLike,
    *,
    step: float | None = None,
    closed: bool | None = None,
    name: str | None = None,
    source: str | None = None,
    kind: str | None = None,
) -> Track:
    """Read a centerline + widths CSV (``x_m,y_m,w_tr_right_m,w_tr_left_m``).

    Parameters
    ----------
    path : str or path-like
        The file.
    step : float, optional
        Station spacing; default 2 m for circuits, 0.5 m for FS courses. [m]
    closed : bool, optional
        Default: decided by the closing rule (see the module docstring).
    name, source, kind : str, optional
        Default: the file stem, the file name, and ``"fs"`` when the median total width is
        under 6 m, else ``"circuit"``.
    """
    fname, text = read_text(path)
    values, rows = read_table(fname, text, CENTERLINE_COLUMNS, min_rows=MIN_CENTERLINE_ROWS)
    for col in (2, 3):
        bad = np.flatnonzero(~((values[:, col] > 0) & (values[:, col] <= MAX_WIDTH)))
        if len(bad):
            i = bad[0]
            limit = "> 0 m" if values[i, col] <= 0 else f"<= {MAX_WIDTH:g} m (a half-width)"
            raise TrackError(
                f"{fname} row {rows[i]}: {CENTERLINE_COLUMNS[col]} must be {limit}, "
                f"got {values[i, col]:g}"
            )
    points, closed = decide_closed(values[:, :2], closed)
    values, rows = values[: len(points)], rows[: len(points)]
    check_rows(fname, points, rows, closed)
    kind = infer_kind(values[:, 2] + values[:, 3], kind)
    return track_from_centerline(
        points[:, 0],
        points[:, 1],
        values[:, 3],
        values[:, 2],
        closed=closed,
        step=check_step(step, fname, kind),
        name=name or display_name(path),
        source=source or fname,
        kind=kind,
        label=fname,
    )


def display_name(path: str | os.PathLike) -> str:
    """A track name from a file name: its stem, with control characters replaced by '?'."""
    stem = FilePath(path).stem
    return "".join(c if c.isprintable() else "?" for c in stem)[:100] or "track"


def track_from_centerline(
    x,
    y,
    width_left,
    width_right,
    *,
    closed: bool,
    step: float,
    name: str,
    source: str = "",
    kind: str = "circuit",
    label: str | None = None,
) -> Track:
    """Build a Track from (possibly sparse) reference-line points with widths.

    A cubic spline (periodic when closed) is fitted through the points and resampled at
    ``step`` [m]; widths [m] are interpolated linearly along the arc length.
    """
    label = label or name
    points = check_points(x, y, closed, label, min_points=4)
    try:
        w_left, w_right = np.asarray(width_left, dtype=float), np.asarray(width_right, dtype=float)
    except (TypeError, ValueError):
        raise TrackError(f"{label}: widths must be numbers") from None
    if not (w_left.shape == w_right.shape == (len(points),)):
        raise TrackError(f"{label}: need one width_left and width_right per point")
    step = check_step(step, label, kind if kind in ("circuit", "fs") else "circuit")
    check_extent(label, geometry.polyline_length(points, closed), step, kind)
    with building(label, step, kind):
        res = geometry.resample_points(points, closed, step)
        period = res.length if closed else None
        return Track(
            name=name,
            closed=closed,
            step=step,
            x=res.points[:, 0],
            y=res.points[:, 1],
            width_left=np.interp(res.distance, res.knot_distance, w_left, period=period),
            width_right=np.interp(res.distance, res.knot_distance, w_right, period=period),
            source=source,
            kind=kind,
            label=label,
        )


__all__ = [
    "check_extent",
    "check_step",
    "decide_closed",
    "read_centerline_csv",
    "read_table",
    "track_from_centerline",
]
