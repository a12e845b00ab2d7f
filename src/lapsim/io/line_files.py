"""Read a racing line saved by lapsim (``line.csv``) or any x/y line CSV."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lapsim.errors import TrackError


def read_line(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a line file with a header: a ``lambda`` column and/or ``x_m`` and ``y_m`` columns.

    Returns
    -------
    dict
        ``{"lambda": ...}`` and/or ``{"x": ..., "y": ...}`` as float arrays. [-], [m]
    """
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise TrackError(f"{p}: line file not found")
    try:
        df = pd.read_csv(p, comment=None)
    except (ValueError, pd.errors.ParserError) as exc:
        raise TrackError(f"{p}: cannot read the line file as CSV ({exc})") from None
    df.columns = [str(c).lstrip("#").strip() for c in df.columns]
    out: dict[str, np.ndarray] = {}
    for key, col in (("lambda", "lambda"), ("x", "x_m"), ("y", "y_m")):
        if col in df.columns:
            values = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise TrackError(
                    f"{p} row {bad[0] + 2}: {col} must be a number, got {df[col].iloc[bad[0]]!r}"
                )
            out[key] = values
    if "lambda" not in out and not ("x" in out and "y" in out):
        raise TrackError(
            f"{p}: a line file needs a 'lambda' column or 'x_m' and 'y_m' columns, "
            f"found {list(df.columns)}"
        )
    if "lambda" in out:
        lam = out["lambda"]
        bad = np.flatnonzero((lam < 0.0) | (lam > 1.0))
        if bad.size:
            raise TrackError(f"{p} row {bad[0] + 2}: lambda must be in [0, 1], got {lam[bad[0]]}")
    return out
