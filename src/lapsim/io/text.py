"""Reading input files safely: size limits, text checks and strict numbers.

Every reader of lapsim (tracks, cone maps, lines, vehicles) reads its file through
:func:`read_text_file`, which refuses, before any parsing and with one message naming the file:
a missing path, a folder or a device instead of a file, a file larger than the limit for its
kind (checked on the size before reading), binary data (NUL bytes), UTF-16 text and anything
else that is not UTF-8 (a UTF-8 byte-order mark is fine). :func:`parse_number` reads a number
the way a CSV of metres should be read: plain decimal or exponent notation only, so ``1_000``,
``0x10``, ``nan`` and ``inf`` are refused instead of being read as numbers.

The limits are generous for real data (the largest bundled track file is 66 kB, a vehicle file
3 kB, a cone map 9 kB) and small enough that a refused file costs well under a second.

>>> parse_number("-1.5e3"), parse_number("1_000"), parse_number("nan")
(-1500.0, None, None)
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

from lapsim.errors import LapsimError, TrackError

MiB = 1 << 20
#: Largest track, line or cone-map CSV read. [bytes]
MAX_TABLE_BYTES = 16 * MiB
#: Largest cone-map YAML read (YAML parses about 10 times slower than CSV). [bytes]
MAX_YAML_BYTES = 1 * MiB
#: Largest vehicle TOML read. [bytes]
MAX_TOML_BYTES = 256 * 1024
#: Most data rows in a track, line or cone CSV (a 20 km circuit at 0.1 m spacing). [-]
MAX_ROWS = 200_000

_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def parse_number(token: str) -> float | None:
    """The value of a plain decimal number (``12``, ``-0.5``, ``1e-3``), else None.

    Python's ``float`` also reads ``1_000``, ``nan``, ``infinity`` and padded text; a data file
    should not, so those give None (the caller names the row and the column).
    """
    token = token.strip()
    if not _NUMBER.fullmatch(token):
        return None
    return float(token)


def number_hint(token: str) -> str:
    """Why ``token`` is not a plain number, for a message: empty or ``" (...)"``."""
    t = token.strip().lower()
    if "_" in t and _NUMBER.fullmatch(t.replace("_", "")):
        return " (write it without '_' digit separators)"
    if t.lstrip("+-") in ("nan", "inf", "infinity"):
        return " (it must be a finite number)"
    if "," in t or ";" in t:
        return " (use ',' between columns and '.' as the decimal point)"
    return ""


def _size(n: int) -> str:
    return f"{n / MiB:.1f} MB" if n >= MiB else f"{n / 1024:.0f} kB"


def read_text_file(
    path: str | os.PathLike,
    *,
    max_bytes: int,
    kind: str = "file",
    error: type[LapsimError] = TrackError,
    label: str | None = None,
) -> tuple[str, str]:
    """Read a UTF-8 text file, refusing anything else with one clear error.

    Parameters
    ----------
    path : str or path-like
        The file.
    max_bytes : int
        Largest size accepted, checked before reading. [bytes]
    kind : str
        What the file should be, for messages ("track file", "vehicle file").
    error : type
        The LapsimError subclass to raise.
    label : str, optional
        What to call the file in messages; default its name (the last part of the path).

    Returns
    -------
    (label, text) : tuple of str
        The text without a UTF-8 byte-order mark.
    """
    p = Path(path)
    name = label or p.name or str(p)
    try:
        info = p.stat()
    except FileNotFoundError:
        raise error(f"{name}: file not found ({p})") from None
    except OSError as exc:
        raise error(f"{name}: cannot read the {kind}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise error(f"{name}: is a folder, expected a {kind}")
    if not stat.S_ISREG(info.st_mode):
        raise error(f"{name}: is not a regular file (a device or pipe?), expected a {kind}")
    if info.st_size > max_bytes:
        raise error(
            f"{name}: the {kind} is {_size(info.st_size)}, larger than the "
            f"{_size(max_bytes)} lapsim reads"
        )
    try:
        with p.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{name}: cannot read the {kind}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{name}: the {kind} is larger than the {_size(max_bytes)} lapsim reads")
    return name, decode_text(data, name, kind, error)


def decode_text(
    data: bytes, name: str, kind: str = "file", error: type[LapsimError] = TrackError
) -> str:
    """``data`` as UTF-8 text (a byte-order mark dropped), else one error naming the byte."""
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise error(f"{name}: the {kind} is UTF-16 text; save it as UTF-8")
    nul = data.find(b"\x00")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise error(
            f"{name}: the {kind} is binary, not text (a NUL byte at line {line}, "
            f"byte {nul + 1}); expected UTF-8 text"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(
            f"{name}: the {kind} is not UTF-8 text: byte 0x{data[exc.start]:02x} at line "
            f"{line}, byte {exc.start + 1}; save it as UTF-8"
        ) from None


def check_row_count(
    text: str, name: str, max_rows: int = MAX_ROWS, error: type[LapsimError] = TrackError
) -> None:
    """Refuse a text with more than ``max_rows`` lines (cheap, before parsing them)."""
    lines = text.count("\n") + 1
    if lines > max_rows + 1:
        raise error(f"{name}: {lines} lines, more than the {max_rows} rows lapsim reads")


__all__ = [
    "MAX_ROWS",
    "MAX_TABLE_BYTES",
    "MAX_TOML_BYTES",
    "MAX_YAML_BYTES",
    "check_row_count",
    "decode_text",
    "number_hint",
    "parse_number",
    "read_text_file",
]
