"""A command's car and track kept between runs, validated and built once.

Validating a car (pydantic builds its schema, then checks every field) and building a track
(its file parsed, the reference line fitted, resampled and checked) cost a lap command more
than the lap itself, yet their results depend only on the file's bytes, the options
(``--set``, ``--step-m``), lapsim's own modules and the versions of Python, NumPy and pydantic.
So the command line loads them through :func:`vehicle` and :func:`track`: the first run
builds them as :func:`~lapsim.io.vehicle_files.load_vehicle` and
:func:`~lapsim.io.track_catalog.load_track` do and keeps the result, pickled, under a key of
all of the above (the text of the file itself, not its name or date, and the size and
modification time of every module of lapsim, as the listings of ``lapsim tracks`` are kept;
for a car, also of the numba and llvmlite that compute its packed form);
later runs with the same key read it back instead (Monza's track in about a millisecond; a
car still imports pydantic and its model's classes, but validates nothing). With the car, its
packed form for the lap kernel is kept after the first lap (:func:`keep_packed`): packing
builds the car's limit envelope with kernels of its own, whose loading from numba's cache
takes longer than the lap. The library's own ``load_vehicle`` and ``load_track`` keep
nothing.

Nothing changes on the way: an input that fails is never kept (the error is the loader's, at
once), nor one whose loading warned or logged a warning (a run from the kept copy would not
say it again), nor one the file changed under while it was built. A read-only array is read
back read-only, and an array that is not contiguous is not kept (numba compiles a kernel per
array layout: a copy of another layout would compile again). The kept entries live in lapsim's
cache folder beside numba's compiled code (:func:`lapsim._paths.cache_file`), at most
:data:`MAX_ENTRIES` of each kind, the least recently used removed first (only files named as
its entries are: nothing else in the folder is ever removed). An entry is written to a
temporary file beside it and renamed over it, so a run that reads while another writes reads
the old entry or the whole new one, never half; an entry that cannot be read is built again,
and where nothing can be written nothing is kept (the run goes on as without the cache). Like
numba's cache and Python's ``__pycache__``, the entries are pickles: whoever can write
lapsim's cache folder can change what runs.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import logging
import os
import pickle
import re
import stat
import sys
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from lapsim import __version__
from lapsim._paths import cache_file, module_stamps

if TYPE_CHECKING:
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

__all__ = ["MAX_ENTRIES", "keep_packed", "track", "vehicle"]

#: Most entries kept of each kind (car, track). [-]
MAX_ENTRIES = 16
#: Largest file whose result is kept (a larger one is refused by its loader). [bytes]
MAX_SOURCE_BYTES = 16 << 20

T = TypeVar("T")

#: The cars :func:`vehicle` gave whose entry holds no packed form yet: id -> (car, entry).
_UNPACKED: dict[int, tuple[Any, Path]] = {}


def vehicle(name_or_path: str | Path, overrides: Mapping[str, Any] | Sequence[str] = ()) -> Vehicle:
    """:func:`~lapsim.io.vehicle_files.load_vehicle` of ``name_or_path`` with ``overrides``,
    kept between runs (see the module's text), with the car's packed form for the lap kernel
    when :func:`keep_packed` kept it."""
    from lapsim.io.vehicle_files import load_vehicle, vehicle_source

    def build() -> dict[str, Any]:
        return {"vehicle": load_vehicle(name_or_path, overrides), "packed": None}

    def source() -> bytes:
        text, label = vehicle_source(name_or_path)
        return f"{label}\n{text}".encode()

    try:
        seen = source()
    except Exception:  # the loader says what is wrong, as it always does
        return build()["vehicle"]
    items = list(overrides.items()) if isinstance(overrides, Mapping) else list(overrides)
    from pydantic.version import VERSION

    from lapsim.vehicle.config import Vehicle

    def whole(kept: Any) -> bool:
        return isinstance(kept, dict) and isinstance(kept.get("vehicle"), Vehicle)

    options = [f"pydantic {VERSION}", repr(items), *_compiler_stamps()]
    kept, entry = _cached("car", options, seen, source, build, whole)
    car = kept["vehicle"]
    if kept["packed"] is not None:
        from lapsim.simulate.lap import remember_packed

        remember_packed(car, kept["packed"])
    elif entry is not None:
        _UNPACKED[id(car)] = (car, entry)
    return car


def keep_packed(car: Vehicle) -> None:
    """Keep the packed form of ``car`` (a car :func:`vehicle` gave, packed by a lap:
    :func:`lapsim.simulate.lap.packed`) with it, so that the next run reads it too; only if
    it reads back as the same type to numba (else the kernel would compile again for it)."""
    found = _UNPACKED.pop(id(car), None)
    if found is None or found[0] is not car or "numba" not in sys.modules:
        return
    import numba

    from lapsim.simulate.lap import packed

    packed_car = packed(car)
    try:
        if numba.typeof(pickle.loads(_dumps(packed_car))) == numba.typeof(packed_car):
            _write_entry(found[1], {"vehicle": car, "packed": packed_car})
    except Exception:  # not kept: packed again next time
        pass


def track(name_or_path: str | os.PathLike[str], step: float | None = None) -> Track:
    """:func:`~lapsim.io.track_catalog.load_track` of ``name_or_path`` at ``step``, kept
    between runs (see the module's text)."""
    from lapsim.io.track_catalog import load_track, track_file

    def build() -> Track:
        return load_track(name_or_path, step=step)

    try:
        path = track_file(name_or_path)

        def source() -> bytes:
            return f"{os.fspath(name_or_path)}\n{path}\n".encode() + _read_bounded(path)

        seen = source()
    except Exception:
        return build()
    from lapsim.track.track import Track

    return _cached("track", [repr(step)], seen, source, build, lambda t: isinstance(t, Track))[0]


class _NotKept(Exception):
    """A result that is not kept (an array that pickling would change)."""


def _read_bounded(path: Path) -> bytes:
    """The bytes of the regular file ``path``, or _NotKept (the loader refuses it)."""
    info = path.stat()
    if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_SOURCE_BYTES:
        raise _NotKept(path)
    with path.open("rb") as handle:
        return handle.read(MAX_SOURCE_BYTES + 1)


@functools.cache
def _code_key() -> str:
    """What every entry depends on besides its own inputs: lapsim's version and modules, the
    versions of Python and NumPy."""
    import numpy as np

    parts = [__version__, sys.version, f"numpy {np.__version__}", *module_stamps()]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _compiler_stamps() -> list[str]:
    """``name:path:size:mtime`` of the ``__init__`` of the numba and the llvmlite this process
    imports, found without importing them: a car's packed form is computed by their compiled
    code, so a car is built and packed again when either is upgraded or another is found."""
    import importlib.util

    stamps = []
    for name in ("numba", "llvmlite"):
        shown = "not found"
        with contextlib.suppress(ImportError, ValueError, OSError):
            spec = importlib.util.find_spec(name)
            if spec is not None and spec.origin:
                info = os.stat(spec.origin)
                shown = f"{spec.origin}:{info.st_size}:{info.st_mtime_ns}"
        stamps.append(f"{name}:{shown}")
    return stamps


def _folder() -> Path | None:
    return cache_file("inputs", suffix="")


def _cached(
    kind: str,
    options: list[str],
    seen: bytes,
    source: Callable[[], bytes],
    build: Callable[[], T],
    whole: Callable[[Any], bool],
) -> tuple[T, Path | None]:
    """The kept result of ``build`` under the key of (``kind``, ``options``, the source bytes
    ``seen``) if ``whole`` accepts it, else ``build()``, kept if it built quietly and
    ``source()`` still reads ``seen``; and the entry it was read from or kept in (None if
    neither)."""
    digest = hashlib.sha256()
    for part in (kind, _code_key(), *options):
        digest.update(part.encode() + b"\0")
    digest.update(seen)
    folder = _folder()
    entry = None if folder is None else folder / _entry_name(kind, digest.hexdigest())
    if entry is not None:
        kept = _read_entry(entry)
        if kept is not None and whole(kept):
            return kept, entry
    value, quiet = _quietly(build)
    if entry is not None and quiet:
        try:
            if source() == seen:
                _write_entry(entry, value)
                return value, entry
        except Exception:  # not kept (an array pickling would change, a full disk)
            pass
    return value, None


#: The name of every entry this module writes: its kind, 32 hex digits of its key.
_ENTRY_NAME = re.compile(r"(car|track)-[0-9a-f]{32}\.pickle")


def _entry_name(kind: str, key: str) -> str:
    name = f"{kind}-{key[:32]}.pickle"
    assert _ENTRY_NAME.fullmatch(name), name
    return name


def _read_entry(entry: Path) -> Any:
    try:
        with entry.open("rb") as handle:
            value = pickle.load(handle)
    except FileNotFoundError:
        return None
    except Exception:  # truncated, or written by something else: built again
        return None
    with contextlib.suppress(OSError):
        os.utime(entry)  # used: the last to be removed
    return value


def _dumps(value: Any) -> bytes:
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(value)
    return buffer.getvalue()


def _write_entry(entry: Path, value: Any) -> None:
    from lapsim.io.atomic import atomic_path

    data = _dumps(value)  # first: a value that is not kept leaves no file
    entry.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(entry) as tmp:
        tmp.write_bytes(data)
    _prune(entry.parent, entry.name.split("-", 1)[0])


def _prune(folder: Path, kind: str) -> None:
    """Remove the least recently used entries of ``kind`` beyond :data:`MAX_ENTRIES`: only
    regular files named as this module names them (:func:`_entry_name`), so nothing else in
    the folder is ever removed. Another run may remove the same entry at the same time, or
    read one as it goes (it keeps the file it opened): both are harmless."""
    entries = []
    for path in folder.glob(f"{kind}-*.pickle"):
        if not _ENTRY_NAME.fullmatch(path.name) or not path.name.startswith(f"{kind}-"):
            continue
        with contextlib.suppress(OSError):
            info = path.lstat()
            if stat.S_ISREG(info.st_mode):
                entries.append((info.st_mtime_ns, path))
    for _, path in sorted(entries, reverse=True)[MAX_ENTRIES:]:
        with contextlib.suppress(OSError):
            path.unlink()


def _read_only(array: Any) -> Any:
    """A read-only array read back (it was pickled as a writable copy)."""
    array.setflags(write=False)
    return array


class _Pickler(pickle.Pickler):
    """Pickles arrays so that they read back as they were (read-only ones read-only), and
    refuses the ones that would not (a view that is not contiguous, a subclass)."""

    def reducer_override(self, obj: Any) -> Any:
        import numpy as np

        if not isinstance(obj, np.ndarray):
            return NotImplemented
        if type(obj) is not np.ndarray or not (obj.flags.c_contiguous or obj.flags.f_contiguous):
            raise _NotKept(f"an array of type {type(obj).__name__} that is not contiguous")
        if obj.flags.writeable:
            return NotImplemented
        return _read_only, (np.array(obj, order="K"),)


def _quietly(build: Callable[[], T]) -> tuple[T, bool]:
    """``build()``, and whether it neither warned nor logged at WARNING or above. What it said
    is said as it would have been, when it ends (before an error it raised propagates)."""
    seen = _Records()
    root = logging.getLogger()
    root.addHandler(seen)
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            value = build()
    finally:
        root.removeHandler(seen)
        for record in seen.records:
            _say_again(record)
        for w in caught:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno, w.file, w.line)
    return value, not seen.records and not caught


def _say_again(record: logging.LogRecord) -> None:
    """Say ``record`` as logging would have without :class:`_Records`: if no handler took it
    (none on its logger or the ones it propagates to), logging's last resort does."""
    logger: logging.Logger | None = logging.getLogger(record.name)
    while logger is not None:
        if logger.handlers:
            return  # handled when it was logged
        logger = logger.parent if logger.propagate else None
    last = logging.lastResort
    if last is not None and record.levelno >= last.level:
        last.handle(record)


class _Records(logging.Handler):
    """Holds the records of WARNING and above (said again when it is removed)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)
