"""Compile lapsim's numba kernels once, before a user's first run pays for it.

numba compiles a function on its first call and keeps the machine code in its cache
(``cache=True``), so without this the first run of each method after an install spends most of
its time compiling. :func:`warm_up` runs the lap simulation and every racing-line method
through the public API (:func:`lapsim.simulate_lap`, :func:`lapsim.optimize_line`) on the
bundled ``oval`` with tiny iteration limits, which compiles and caches everything they call.
``make install`` and ``make demo`` run it (``lapsim warmup``); after a plain ``pip install``
the first lap simulation or optimization runs it, with one line on stderr while it compiles.

Whether it has run is kept in a small marker file next to the cache, keyed on the lapsim
version, the Python and numba installs and the size and modification time of every module of
the package; it also lists the cache index files numba wrote, so a deleted cache is noticed. The
automatic warm-up on first use is off in a source checkout (an editable install: the tests and
``make`` see to the cache there) and when ``LAPSIM_WARMUP=0``; ``LAPSIM_WARMUP=1`` turns it on
there too.

>>> isinstance(fingerprint(), str)
True
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from lapsim import __version__
from lapsim._paths import cache_file, module_stamps, user_cache_dir, writable

#: The racing-line runs of a warm-up: method, tiny options (if the method no longer takes
#: them, it runs with its defaults). ``gates`` runs twice, with few and with many design gates:
#: on many it takes a compiled path of its own (the spline's windowed influence).
RUNS: tuple[tuple[str, dict[str, object]], ...] = (
    ("centerline", {}),
    ("shortest", {}),
    ("mincurv", {"iterations": 1}),
    ("gates", {"starts": "centre", "max_iter": 1, "workers": 1}),
    ("gates", {"starts": "centre", "max_iter": 1, "workers": 1, "gate_step": 4.0}),
    ("mintime", {"max_iter": 5}),
)
#: The methods warmed up.
METHODS = tuple(dict.fromkeys(method for method, _ in RUNS))
#: The bundled tracks driven: a small closed circuit for every method, a short open course for
#: the lap simulation (a standing start).
TRACK, OPEN_TRACK, CAR = "oval", "acceleration", "fsae"
#: The environment switch: "0" never warms up on first use, "1" also in a source checkout.
ENV_SWITCH = "LAPSIM_WARMUP"
#: How long a warm-up takes when none has been timed yet (2 cores, no other load). [s]
DEFAULT_SECONDS = 25.0
MARKER_NAME = "lapsim-warmup.json"

_PACKAGE_DIR = Path(__file__).resolve().parent
_log = logging.getLogger("lapsim")
_active = False  # a warm-up is running in this process (its own API calls must not recurse)


@dataclass(frozen=True, slots=True)
class Step:
    """One public call of a warm-up."""

    name: str
    seconds: float  # [s]
    error: str = ""  # the failure, one line; "" when it ran


@dataclass(frozen=True, slots=True)
class WarmupReport:
    """What :func:`warm_up` ran, how long it took and what failed."""

    steps: tuple[Step, ...]
    seconds: float  # [s]
    interrupted: bool = False

    @property
    def failed(self) -> tuple[Step, ...]:
        """The steps that raised."""
        return tuple(s for s in self.steps if s.error)


# -- where the marker lives and what it is keyed on ---------------------------------------------


def marker_path(package_dir: Path = _PACKAGE_DIR) -> Path | None:
    """The marker file, where numba keeps the package's cache: under ``NUMBA_CACHE_DIR`` if
    set, else in the package's ``__pycache__`` if writable, else in the user's cache folder;
    None if none of them can be written (then nothing is recorded)."""
    return cache_file("warmup", package_dir)


def _numba_stamp() -> str:
    """numba's install, without importing it: its location, size and modification time (a
    new numba version invalidates the cache)."""
    from importlib.util import find_spec

    spec = find_spec("numba")
    if spec is None or not spec.origin:
        return ""
    st = os.stat(spec.origin)
    return f"{spec.origin}:{st.st_size}:{st.st_mtime_ns}"


def fingerprint(package_dir: Path = _PACKAGE_DIR) -> str:
    """What the cache depends on: the lapsim, Python and numba installs, numba's
    code-generation settings and the size and modification time of every module of the
    package."""
    parts = [__version__, sys.version, sys.platform, _numba_stamp()]
    parts += [
        f"{k}={os.environ.get(k, '')}"
        for k in ("NUMBA_CACHE_DIR", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_OPT")
    ]
    parts += module_stamps(package_dir)
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def read_marker(path: Path | None) -> dict[str, object] | None:
    """The marker's content, or None if it is missing or unreadable."""
    if path is None:
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_warm(path: Path | None = None, key: str | None = None) -> bool:
    """Whether a warm-up has run for this very package and its cache is still there."""
    data = read_marker(marker_path() if path is None else path)
    if data is None or data.get("key") != (fingerprint() if key is None else key):
        return False
    index_files = data.get("index_files")
    return isinstance(index_files, list) and all(os.path.exists(str(p)) for p in index_files)


def write_marker(
    path: Path, key: str, report: WarmupReport, index_files: list[str], compile_seconds: float
) -> None:
    """Record a finished warm-up (atomically: a half-written marker never reads as warm).

    ``compile_seconds`` is what the next cold warm-up is announced to take. [s]"""
    data = {
        "key": key,
        "lapsim": __version__,
        "seconds": round(compile_seconds, 1),
        "last_run_s": round(report.seconds, 1),
        "failed": [s.name for s in report.failed],
        "index_files": sorted(index_files),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".warmup-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def cache_index_files() -> list[str]:
    """The numba cache index files (``*.nbi``) of every compiled function that lapsim has
    loaded and that exist now (empty if numba's layout is not the expected one)."""
    found = set()
    for name, module in list(sys.modules.items()):
        if not (name == "lapsim" or name.startswith("lapsim.")) or module is None:
            continue
        for value in list(vars(module).values()):
            cache = getattr(value, "_cache", None)  # a numba dispatcher's FunctionCache
            index = getattr(getattr(cache, "_cache_file", cache), "_index_path", None)
            if isinstance(index, str) and os.path.exists(index):
                found.add(index)
    return sorted(found)


def estimate_seconds(path: Path | None) -> float:
    """How long the warm-up should take: the last one timed here, else the default. [s]"""
    seconds = (read_marker(path) or {}).get("seconds")
    return float(seconds) if isinstance(seconds, (int, float)) and seconds > 0 else DEFAULT_SECONDS


# -- when it runs by itself -------------------------------------------------------------------


def in_source_checkout(package_dir: Path = _PACKAGE_DIR) -> bool:
    """Whether the package runs from a source tree (an editable install), not an installed
    copy: a ``pyproject.toml`` beside the package or beside its ``src`` folder."""
    return any(
        (d / "pyproject.toml").is_file() for d in (package_dir.parent, package_dir.parent.parent)
    )


def auto_enabled(package_dir: Path = _PACKAGE_DIR) -> bool:
    """Whether the first lap simulation or optimization warms up the cache by itself."""
    switch = os.environ.get(ENV_SWITCH, "").strip().lower()
    if switch in ("0", "no", "off", "false") or os.environ.get("NUMBA_DISABLE_JIT", "0") != "0":
        return False
    return switch in ("1", "yes", "on", "true") or not in_source_checkout(package_dir)


def ensure_cache_location() -> None:
    """Point numba at a temporary cache folder when it could write none of its own (the
    package's ``__pycache__`` read-only and no writable user cache folder), instead of failing
    on the first compiled module."""
    if os.environ.get("NUMBA_CACHE_DIR") or writable(_PACKAGE_DIR / "__pycache__"):
        return
    if writable(user_cache_dir() / "numba"):
        return
    fallback = (
        Path(tempfile.gettempdir()) / f"lapsim-numba-cache-{os.getuid()}"
        if hasattr(os, "getuid")
        else Path(tempfile.gettempdir()) / "lapsim-numba-cache"
    )
    os.environ["NUMBA_CACHE_DIR"] = str(fallback)
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = str(fallback)  # type: ignore[attr-defined]


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock beside ``path`` while a warm-up runs (two first uses at once: the
    second waits for the first, then finds the cache warm)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, at worst both compile
        yield
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(path.with_name(path.name + ".lock"), "w")  # noqa: SIM115 (held until the end)
    except OSError:
        yield
        return
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX)
        except OSError:  # a file system without locks
            yield
            return
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def message(seconds: float) -> str:
    """The line shown while the kernels compile."""
    return f"compiling lapsim's kernels once (about {seconds:.0f} s)..."


def ensure_warm(notify: Callable[[str], None] | None = None) -> WarmupReport | None:
    """Warm up the cache if it is cold and :func:`auto_enabled`; returns the report, or None
    if nothing ran. ``notify`` gets the one line said while it compiles (default: a warning
    of the ``lapsim`` logger, which reaches stderr when logging is not configured)."""
    ensure_cache_location()
    if _active or not auto_enabled():
        return None
    try:
        path = marker_path()
        if path is None:  # nowhere to record it: warming up on every run would cost more
            return None
        key = fingerprint()
        if is_warm(path, key):
            return None
    except OSError as exc:  # an unreadable install: run as if warm, numba compiles lazily
        _log.debug("lapsim: warm-up check failed (%s)", exc)
        return None
    with _locked(path):
        if is_warm(path, key):  # another process warmed it while this one waited
            return None
        (notify or _log.warning)(message(estimate_seconds(path)))
        return _run_and_record(path, key)


def _run_and_record(path: Path, key: str) -> WarmupReport:
    started = time.time()
    report = warm_up()
    if not report.interrupted:
        index_files = cache_index_files()
        try:  # an index written now means numba compiled: the time is worth announcing
            compiled = any(os.stat(p).st_mtime >= started - 1.0 for p in index_files)
        except OSError:
            compiled = False
        seconds = report.seconds if compiled else estimate_seconds(path)
        try:
            write_marker(path, key, report, index_files, seconds)
        except OSError as exc:
            _log.warning("lapsim: could not record the warm-up in %s (%s)", path, exc)
    return report


def run(
    *, force: bool = False, notify: Callable[[str], None] | None = None
) -> tuple[WarmupReport | None, Path | None]:
    """The ``lapsim warmup`` command: warm up unless already warm (or ``force``), record it.

    Returns the report (None if it was warm already) and the marker's path."""
    ensure_cache_location()
    path = marker_path()
    key = fingerprint()
    if not force and path is not None and is_warm(path, key):
        return None, path
    if notify is not None:
        notify(message(estimate_seconds(path)))
    if path is None:
        return warm_up(), None
    with _locked(path):
        return _run_and_record(path, key), path


# -- the warm-up itself ------------------------------------------------------------------------


def _one_line(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())[:300]


def warm_up(methods: tuple[str, ...] | None = None) -> WarmupReport:
    """Run the lap simulation and each racing-line method once on the bundled oval, so that
    numba compiles and caches everything they call.

    Only public calls are made. A call that fails is reported, not raised (the other methods
    are still warmed up); a stop request (Ctrl-C inside :func:`lapsim.interrupt.catching_signals`)
    ends it after the running call, with ``interrupted`` set.

    Parameters
    ----------
    methods : tuple of str, optional
        The racing-line methods to run (of :data:`METHODS`); default all.
    """
    global _active
    import lapsim
    from lapsim import interrupt

    started = time.perf_counter()
    steps: list[Step] = []
    was_active, _active = _active, True
    try:
        for name, call in _calls(lapsim, methods):
            if interrupt.requested():
                return WarmupReport(tuple(steps), time.perf_counter() - started, True)
            t0 = time.perf_counter()
            try:
                call()
            except Exception as exc:  # one broken method must not stop the others' warm-up
                steps.append(Step(name, time.perf_counter() - t0, _one_line(exc)))
            else:
                steps.append(Step(name, time.perf_counter() - t0))
    finally:
        _active = was_active
    return WarmupReport(tuple(steps), time.perf_counter() - started, interrupt.requested())


def _calls(lapsim, methods: tuple[str, ...] | None) -> Iterator[tuple[str, Callable[[], object]]]:
    state: dict[str, object] = {}

    def load() -> None:
        state["car"] = lapsim.load_vehicle(CAR)
        state["track"] = lapsim.load_track(TRACK)
        state["open"] = lapsim.load_track(OPEN_TRACK)

    yield "load", load  # the caller runs each call before asking for the next
    if "car" not in state:
        return
    yield "simulate", lambda: lapsim.simulate_lap(state["track"], state["car"])
    yield "simulate (open course)", lambda: lapsim.simulate_lap(state["open"], state["car"])
    if methods is None:
        yield "simulate --drivable", functools.partial(_drivable, state)
        yield "setup shifts", functools.partial(_shifts, state)
    for method, options in RUNS:
        if methods is None or method in methods:
            label = (
                f"{method} (gate_step={options['gate_step']})" if "gate_step" in options else method
            )
            yield label, functools.partial(_optimize, lapsim, state, method, options)


def _drivable(state: dict[str, object]) -> None:
    """The drivable lap's pass, on a closed and an open course."""
    from lapsim.simulate.drivability import DriverLimits
    from lapsim.simulate.lap import simulate_lap

    for track in ("track", "open"):
        simulate_lap(state[track], state["car"], driver=DriverLimits())  # type: ignore[arg-type]


def _shifts(state: dict[str, object]) -> None:
    """The shift-point study's compiled parts: a lap on a schedule, the dynamic programme."""
    from lapsim.studies.shifts import optimize_shifts

    for track in ("track", "open"):
        optimize_shifts(state[track], state["car"], max_sweeps=1)  # type: ignore[arg-type]


def _optimize(lapsim, state: dict[str, object], method: str, options: dict[str, object]) -> None:
    try:
        lapsim.optimize_line(state["track"], state["car"], method, **options)
    except lapsim.LapsimError:
        if not options:
            raise
        lapsim.optimize_line(state["track"], state["car"], method)  # its options have changed
