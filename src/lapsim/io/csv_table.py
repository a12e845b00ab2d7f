"""Writing result tables as CSV, byte for byte as ``pandas.DataFrame.to_csv`` writes them.

The run folders' ``lap.csv`` and ``line.csv`` were written by pandas; importing pandas costs
several times the write itself, so :func:`write_csv` writes the same bytes with the standard
library: a header of the column names, then one row per point; floating-point numbers with
``float_format`` (``%.10g``: 10 significant digits, as ``to_csv(float_format="%.10g")``),
NaN as an empty field, integers and words as they are, quoted where ``csv`` must (pandas'
``QUOTE_MINIMAL``), lines ended by ``os.linesep`` (pandas' default), UTF-8.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

#: Format of floating-point values in lapsim's result files (``to_csv(float_format=...)``).
FLOAT_FORMAT = "%.10g"


def _formatted(values: Iterable[Any], float_format: str) -> list[Any]:
    """One column as what pandas hands the csv writer: formatted floats ('' for NaN), ints and
    booleans as they are (csv writes their str()), strings as they are ('' for a missing one)."""
    arr = np.asarray(values)
    if arr.dtype.kind == "f":
        return [float_format % v if v == v else "" for v in arr.tolist()]
    if arr.dtype.kind in "iub":
        return arr.tolist()
    return [
        "" if v is None or (isinstance(v, float) and math.isnan(v)) else v for v in arr.tolist()
    ]


def write_csv(
    path: str | os.PathLike[str],
    columns: Mapping[str, Iterable[Any]],
    float_format: str = FLOAT_FORMAT,
) -> None:
    """Write ``columns`` (name -> equally long 1-D values) as a CSV table to ``path``.

    The bytes are those of ``pandas.DataFrame(columns).to_csv(path, index=False,
    float_format=float_format)``.

    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
    >>> write_csv(out, {"s_m": np.array([0.0, 1.5, np.nan]), "gear": np.array([1, 2, 2]),
    ...                 "limit": ["power", "a, b", "braking"]})
    >>> print(out.read_text(), end="")
    s_m,gear,limit
    0,1,power
    1.5,2,"a, b"
    ,2,braking
    """
    names = list(columns)
    data = [_formatted(columns[name], float_format) for name in names]
    lengths = {len(col) for col in data}
    if len(lengths) > 1:
        sizes = {name: len(col) for name, col in zip(names, data, strict=True)}
        raise ValueError(f"columns of unequal length: {sizes}")
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator=os.linesep)
        writer.writerow(names)
        writer.writerows(zip(*data, strict=True))


__all__ = ["FLOAT_FORMAT", "write_csv"]
