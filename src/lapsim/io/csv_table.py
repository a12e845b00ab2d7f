"""Writing result tables as CSV, byte for byte as ``pandas.DataFrame.to_csv`` writes them.

The run folders' ``lap.csv`` and ``line.csv`` were written by pandas; importing pandas costs
several times the write itself, so :func:`write_csv` writes the same bytes with the standard
library: a header of the column names, then one row per point; floating-point numbers with
``float_format`` (``%.10g``: 10 significant digits, as ``to_csv(float_format="%.10g")``),
NaN as an empty field, integers and words as they are, quoted where ``csv`` must (pandas'
``QUOTE_MINIMAL``), lines ended by ``os.linesep`` (pandas' default), UTF-8.

Each row is formatted by one ``%`` of a format made of the columns' formats (numbers need no
quoting; any other field is quoted by ``csv`` itself, once per distinct value), so a table of
thousands of rows is written at C speed rather than a value at a time.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

#: Format of floating-point values in lapsim's result files (``to_csv(float_format=...)``).
FLOAT_FORMAT = "%.10g"

#: A float format of one conversion and nothing else: what it writes needs no quoting.
_ONE_CONVERSION = re.compile(r"%[-+ #0]*\d*(\.\d+)?[eEfFgG]")


class _Quoter:
    """A field of any other kind as ``csv`` writes it within a row of several fields: quoted
    where it must be, a value that is not a string as its ``str``; each distinct value once."""

    def __init__(self) -> None:
        self._buffer = io.StringIO()
        self._writer = csv.writer(self._buffer, lineterminator="\n")
        self._known: dict[Any, str] = {}

    def __call__(self, value: Any) -> str:
        key = (type(value), value)
        try:
            return self._known[key]
        except KeyError:
            pass
        except TypeError:  # not hashable: not kept
            return self._render(value)
        text = self._known[key] = self._render(value)
        return text

    def _render(self, value: Any) -> str:
        self._buffer.seek(0)
        self._buffer.truncate()
        self._writer.writerow([value, ""])  # the second field: never the only one in its row
        return self._buffer.getvalue()[: -len(",\n")]


def _cells(values: Iterable[Any], float_format: str) -> list[Any]:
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


def _column(values: Iterable[Any], float_format: str, quote: _Quoter) -> tuple[str, list[Any]]:
    """One column as a ``%`` format and the values it formats into its fields."""
    arr = np.asarray(values)
    kind = arr.dtype.kind
    if kind == "f" and not np.isnan(arr).any():
        return float_format, arr.tolist()
    if kind in "iub":
        return "%s", arr.tolist()  # str() of an int or a bool, as csv writes it
    if kind == "f":  # with NaN: formatted one by one ('' for NaN), nothing to quote
        return "%s", _cells(arr, float_format)
    return "%s", [quote(v) for v in _cells(arr, float_format)]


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
    quick = len(names) > 1 and _ONE_CONVERSION.fullmatch(float_format) is not None
    if quick:
        quote = _Quoter()
        formats, data = zip(*(_column(columns[n], float_format, quote) for n in names), strict=True)
    else:  # one column (an empty field alone on its row is quoted) or an unusual format
        formats, data = (), tuple(_cells(columns[n], float_format) for n in names)
    lengths = {len(col) for col in data}
    if len(lengths) > 1:
        sizes = {name: len(col) for name, col in zip(names, data, strict=True)}
        raise ValueError(f"columns of unequal length: {sizes}")
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator=os.linesep)
        writer.writerow(names)
        if quick:
            row = ",".join(formats) + os.linesep
            handle.write("".join(map(row.__mod__, zip(*data, strict=True))))
        else:
            writer.writerows(zip(*data, strict=True))


__all__ = ["FLOAT_FORMAT", "write_csv"]
