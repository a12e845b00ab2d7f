"""Read a racing line saved by lapsim (``line.csv``) or any x/y line CSV.

The file has one header line naming its columns (a leading ``#`` is allowed) and one point per
row: a ``lambda`` column (0 = left boundary, 1 = right, one per gate) and/or ``x_m`` and
``y_m`` columns. Other columns are ignored. Errors are :class:`~lapsim.errors.TrackError`
naming the file as given, the 1-based line and the column.

Whether the line lies on a track and runs it is checked where the track is known, by
:func:`lapsim.simulate_lap` (see :mod:`lapsim.track.on_track`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lapsim.errors import TrackError
from lapsim.io.text import (
    MAX_TABLE_BYTES,
    check_row_count,
    number_hint,
    parse_number,
    read_text_file,
)

#: Fewest points of a line file (a line must run a whole course). [-]
MIN_LINE_POINTS = 4
#: Largest coordinate read. [m]
MAX_COORDINATE = 1e8

_COLUMNS = (("lambda", "lambda"), ("x", "x_m"), ("y", "y_m"))


def _header(line: str) -> list[str]:
    return [c.strip().lstrip("#").strip() for c in line.split(",")]


def read_line(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a line file with a header: a ``lambda`` column and/or ``x_m`` and ``y_m`` columns.

    Returns
    -------
    dict
        ``{"lambda": ...}`` and/or ``{"x": ..., "y": ...}`` as float arrays. [-], [m]

    Raises
    ------
    TrackError
        A missing, too large, binary or non-UTF-8 file; no header with the needed columns; a
        row with the wrong number of values; a value that is not a plain finite number; lambda
        outside [0, 1]; fewer than :data:`MIN_LINE_POINTS` points; two consecutive rows at
        the same x/y point.
    """
    label = str(Path(path))
    _, text = read_text_file(path, max_bytes=MAX_TABLE_BYTES, kind="line file", label=label)
    check_row_count(text, label)
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.strip()), None)
    if start is None:
        raise TrackError(
            f"{label}: the line file is empty; expected a header with lambda or "
            "x_m,y_m and one row per point"
        )
    names = _header(lines[start])
    wanted = {key: names.index(col) for key, col in _COLUMNS if col in names}
    if "lambda" not in wanted and not ("x" in wanted and "y" in wanted):
        shown = ", ".join(repr(n[:30]) for n in names[:10]) + (", ..." if len(names) > 10 else "")
        raise TrackError(
            f"{label} line {start + 1}: a line file needs a 'lambda' column or 'x_m' and 'y_m' "
            f"columns in its header, found [{shown}]"
        )
    values: dict[str, list[float]] = {key: [] for key in wanted}
    rows: list[int] = []
    for lineno in range(start + 2, len(lines) + 1):
        line = lines[lineno - 1].strip()
        if not line or line.startswith("#"):
            continue
        tokens = [t.strip() for t in line.split(",")]
        if len(tokens) != len(names):
            raise TrackError(
                f"{label} line {lineno}: {len(tokens)} values, but the header names "
                f"{len(names)} columns"
            )
        for key, idx in wanted.items():
            token, col = tokens[idx], dict(_COLUMNS)[key]
            value = parse_number(token)
            if value is None:
                shown = repr(token) if len(token) <= 40 else repr(token[:37]) + "..."
                raise TrackError(
                    f"{label} line {lineno}: {col} must be a finite number, got "
                    f"{shown}{number_hint(token)}"
                )
            if key == "lambda" and not 0.0 <= value <= 1.0:
                raise TrackError(
                    f"{label} line {lineno}: lambda must be in [0, 1] (0 = left "
                    f"boundary, 1 = right), got {token}"
                )
            if key != "lambda" and abs(value) > MAX_COORDINATE:
                raise TrackError(
                    f"{label} line {lineno}: {col} = {token} is out of range; "
                    f"coordinates must be within +-{MAX_COORDINATE:g} m"
                )
            values[key].append(value)
        rows.append(lineno)
    if len(rows) < MIN_LINE_POINTS:
        raise TrackError(
            f"{label}: a line needs at least {MIN_LINE_POINTS} points (rows), got {len(rows)}"
        )
    out = {key: np.array(v, dtype=float) for key, v in values.items()}
    if "x" in out and "y" in out:
        step = np.hypot(np.diff(out["x"]), np.diff(out["y"]))
        same = np.flatnonzero(step < 1e-6)
        if same.size:
            i = int(same[0])
            raise TrackError(
                f"{label} lines {rows[i]} and {rows[i + 1]}: the same point "
                f"({out['x'][i]:.6g}, {out['y'][i]:.6g}) twice in a row; consecutive points "
                "must differ"
            )
    return out
