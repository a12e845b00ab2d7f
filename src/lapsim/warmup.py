"""Compile lapsim's numba kernels once, before a user's first run pays for it: ``lapsim warmup``.

numba compiles a function on its first call, once per combination of argument types (a
specialization), and keeps the machine code in its cache (:mod:`lapsim._jit`); without a
warm-up the first run of each method after an install spends most of its time compiling.
:func:`warm_up` runs every case of :data:`CASES` (the lap simulation, each racing-line
method and each study with compiled parts of its own, through the public API on small bundled
inputs), so that each kernel is compiled with each specialization a real run uses, and cached:
after it, the first run of any method loads its kernels instead of compiling them.

The cases run in :data:`WORKERS` worker processes (``python -m lapsim.warmup``), one case at a
time each, handed out in the order of :data:`CASES` to whichever worker is free: numba
compiles one function at a time in a process, so on two cores two processes compile about
twice as fast. numba writes its cache index by reading it, adding an entry and writing it
back; two processes saving entries of one function at once could lose one, so the workers
hold a file lock across each save (:func:`_lock_cache_saves`; where that is not possible the
cases run one after another in this process). ``make install`` and ``make demo`` run the
warm-up. From an empty cache on the project's 2-core machine, with other work keeping both
cores busy (load average 7 to 10), it took 76 and 93 s, against 171 and 178 s for the
one-process warm-up it replaced run alternately in the same stretch. With the exact gear
schedule's programme and the gearing study's heuristic among its cases and the issue-18
kernel, it took 81 and 98 s (148 and 181 s of processor) on the idle machine, 2026-12-22;
with the lap kernel's helpers inlined and compiled without reference counting (a lap 1.6-1.9x
faster) and the programme's bound, 116 s (216 s of processor), the same machine idle, the
same day (:data:`MEASURED_SECONDS`); ``benchmarks/bench_startup.py --first-use`` measures it.

Whether it has run is kept in a small marker file next to the cache, keyed on the lapsim
version, the Python and numba installs and the size and modification time of every module of
the package; it also lists the cache index files numba wrote, so a deleted cache is noticed.

To warm up a new compiled path, add a :class:`Case` to :data:`CASES` (a function of the
loaded :class:`Inputs`, calling the public API as a user's run would), and a run of it on
other inputs to ``REAL_RUNS`` in ``tests/unit/test_warmup.py``, whose slow test checks that
after a warm-up from an empty cache no first run compiles anything.

>>> isinstance(fingerprint(), str)
True
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NamedTuple

from lapsim import __version__
from lapsim._paths import cache_file, module_stamps

# -- the cases -----------------------------------------------------------------------------------


class Inputs(NamedTuple):
    """What the cases drive: a small closed circuit, a short open course, a car."""

    track: Any  # Track: the bundled oval
    open_track: Any  # Track: the bundled acceleration run (a standing start)
    car: Any  # Vehicle: the bundled FSAE car


@dataclass(frozen=True, slots=True)
class Case:
    """One run of a warm-up: its name and what it calls."""

    name: str
    run: Callable[[Inputs], object]


def _simulate(i: Inputs) -> None:
    from lapsim.simulate.lap import simulate_lap

    simulate_lap(i.track, i.car)
    simulate_lap(i.open_track, i.car)


def _drivable(i: Inputs) -> None:
    """The drivable lap's pass, on a closed and an open course."""
    from lapsim.simulate.drivability import DriverLimits
    from lapsim.simulate.lap import simulate_lap

    for track in (i.track, i.open_track):
        simulate_lap(track, i.car, driver=DriverLimits())


def _shifts(i: Inputs) -> None:
    """The shift-point study's compiled parts: a lap on a schedule, the exact least-time
    schedule it starts from (also ``simulate --gears optimal``'s)."""
    from lapsim.studies.shifts import optimize_shifts

    for track in (i.track, i.open_track):
        optimize_shifts(track, i.car, max_sweeps=1)


def _gearing(i: Inputs) -> None:
    """The gearing study's quick schedule (the two-label heuristic) and the driver's rules
    on the exact one (a shift interval)."""
    from lapsim.simulate.drivability import DriverLimits
    from lapsim.simulate.lap import simulate_lap
    from lapsim.studies.shifts import heuristic_schedule

    for track in (i.track, i.open_track):
        heuristic_schedule(track, i.car)
        simulate_lap(track, i.car, gears="optimal", driver=DriverLimits())


def _method(method: str, **options: Any) -> Callable[[Inputs], None]:
    """A racing-line method on the oval, with tiny iteration limits."""

    def run(i: Inputs) -> None:
        from lapsim.optimize.api import optimize_line

        optimize_line(i.track, i.car, method, **options)

    return run


#: Every case, in the order they are handed out (the longest first, so that the two workers
#: finish together). ``gates`` runs twice, with few and with many design gates: on many it
#: takes a compiled path of its own (the spline's windowed influence).
CASES: tuple[Case, ...] = (
    Case("simulate", _simulate),
    Case("simulate --drivable", _drivable),
    Case("setup shifts", _shifts),
    Case("gearing and optimal gears", _gearing),
    Case("gates", _method("gates", starts="centre", max_iter=1, workers=1)),
    Case("gates (many gates)", _method("gates", starts="centre", max_iter=1, gate_step=4.0)),
    Case("mintime", _method("mintime", max_iter=5)),
    Case("mincurv", _method("mincurv", iterations=1)),
    Case("shortest", _method("shortest")),
    Case("centerline", _method("centerline")),
)
#: The racing-line methods the cases run.
METHODS = ("centerline", "shortest", "mincurv", "gates", "mintime")
#: The bundled inputs: a small closed circuit, a short open course, a car.
TRACK, OPEN_TRACK, CAR = "oval", "acceleration", "fsae"
#: Worker processes of a warm-up: the cores, at most 2 (more compete for the shared kernels).
WORKERS = max(1, min(2, os.cpu_count() or 1))
#: A warm-up from an empty cache on two idle cores: 116 s measured (see the module's text);
#: said until one has run here. [s]
MEASURED_SECONDS = 115.0
MARKER_NAME = "lapsim-warmup.json"

_PACKAGE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True, slots=True)
class Step:
    """One case of a warm-up."""

    name: str
    seconds: float  # [s]
    error: str = ""  # the failure, one line; "" when it ran


@dataclass(frozen=True, slots=True)
class WarmupReport:
    """What :func:`warm_up` ran, how long it took and what failed."""

    steps: tuple[Step, ...]
    seconds: float  # [s]
    interrupted: bool = False
    index_files: tuple[str, ...] = ()  # numba's cache index files of the kernels it ran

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


def write_marker(path: Path, key: str, report: WarmupReport, compile_seconds: float) -> None:
    """Record a finished warm-up (atomically: a half-written marker never reads as warm).

    ``compile_seconds`` is what the next cold warm-up is announced to take. [s]"""
    data = {
        "key": key,
        "lapsim": __version__,
        "seconds": round(compile_seconds, 1),
        "last_run_s": round(report.seconds, 1),
        "failed": [s.name for s in report.failed],
        "index_files": sorted(report.index_files),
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
    loaded in this process and that exist now (empty if numba's layout is not the expected
    one)."""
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
    """How long a warm-up from an empty cache takes: the last one timed here, else the
    measured figure (:data:`MEASURED_SECONDS`). [s]"""
    seconds = (read_marker(path) or {}).get("seconds")
    return float(seconds) if isinstance(seconds, (int, float)) and seconds > 0 else MEASURED_SECONDS


def message(seconds: float) -> str:
    """The line shown while the kernels compile."""
    return (
        f"compiling lapsim's kernels once (about {seconds:.0f} s on {WORKERS} "
        f"core{'s' if WORKERS > 1 else ''})..."
    )


@contextlib.contextmanager
def _file_lock(path: Path) -> Iterator[bool]:
    """An exclusive lock on the file ``path`` (made if need be) while the block runs; yields
    whether it is held (False where the platform or the file system has no locks)."""
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield False
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(path, "w")  # noqa: SIM115 (held until the end)
    except OSError:
        yield False
        return
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX)
        except OSError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def run(
    *, force: bool = False, notify: Callable[[str], None] | None = None
) -> tuple[WarmupReport | None, Path | None]:
    """The ``lapsim warmup`` command: warm up unless already warm (or ``force``), record it.

    Returns the report (None if it was warm already) and the marker's path."""
    path = marker_path()
    key = fingerprint()
    if not force and path is not None and is_warm(path, key):
        return None, path
    if notify is not None:
        notify(message(estimate_seconds(path)))
    if path is None:
        return warm_up(), None
    with _file_lock(path.with_name(path.name + ".lock")):  # a second warm-up waits
        return _run_and_record(path, key), path


def _run_and_record(path: Path, key: str) -> WarmupReport:
    started = time.time()
    report = warm_up()
    if not report.interrupted:
        try:  # an index written now means numba compiled: the time is worth announcing
            compiled = any(os.stat(p).st_mtime >= started - 1.0 for p in report.index_files)
        except OSError:
            compiled = False
        seconds = report.seconds if compiled else estimate_seconds(path)
        try:
            write_marker(path, key, report, seconds)
        except OSError as exc:
            import logging

            logging.getLogger("lapsim").warning(
                "lapsim: could not record the warm-up in %s (%s)", path, exc
            )
    return report


# -- the warm-up itself ------------------------------------------------------------------------


def _one_line(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())[:300]


def warm_up(cases: tuple[str, ...] | None = None, workers: int | None = None) -> WarmupReport:
    """Run each case of :data:`CASES` once, so that numba compiles and caches everything
    they call.

    A case that fails is reported, not raised (the others are still warmed up); a stop
    request (Ctrl-C inside :func:`lapsim.interrupt.catching_signals`) ends it after the
    running cases, with ``interrupted`` set.

    Parameters
    ----------
    cases : tuple of str, optional
        The names of the cases to run (of :data:`CASES`); default all.
    workers : int, optional
        Worker processes, default :data:`WORKERS`; 0 runs the cases in this process.
    """
    from lapsim import interrupt

    names = [c.name for c in CASES if cases is None or c.name in cases]
    unknown = sorted(set(cases or ()) - {c.name for c in CASES})
    if unknown:
        raise ValueError(f"unknown warm-up cases {unknown}; expected some of the CASES")
    count = WORKERS if workers is None else workers
    started = time.perf_counter()
    if count <= 0 or len(names) <= 1:
        steps, files = _run_here(names)
    else:
        steps, files = _run_in_workers(names, min(count, len(names)))
    return WarmupReport(
        tuple(steps), time.perf_counter() - started, interrupt.requested(), tuple(files)
    )


def _inputs() -> Inputs:
    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle

    return Inputs(load_track(TRACK), load_track(OPEN_TRACK), load_vehicle(CAR))


def _run_here(names: list[str]) -> tuple[list[Step], list[str]]:
    """The cases ``names`` one after another in this process; their steps and index files."""
    from lapsim import interrupt

    steps: list[Step] = []
    t0 = time.perf_counter()
    try:
        inputs = _inputs()
    except Exception as exc:
        return [Step("load", time.perf_counter() - t0, _one_line(exc))], []
    by_name = {c.name: c for c in CASES}
    for name in names:
        if interrupt.requested():
            break
        steps.append(_run_case(by_name[name], inputs))
    return steps, cache_index_files()


def _run_case(case: Case, inputs: Inputs) -> Step:
    t0 = time.perf_counter()
    try:
        case.run(inputs)
    except Exception as exc:  # one broken case must not stop the others' warm-up
        return Step(case.name, time.perf_counter() - t0, _one_line(exc))
    return Step(case.name, time.perf_counter() - t0)


class _Worker:
    """A ``python -m lapsim.warmup`` process: it reads case names, one a line, and answers
    each with a JSON line (its step); at the end of its input, a last line with its index
    files."""

    def __init__(self) -> None:
        import subprocess

        env = dict(os.environ)
        here = str(_PACKAGE_DIR.parent)  # this lapsim, not another
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (here, env.get("PYTHONPATH"))))
        self.process = subprocess.Popen(
            [sys.executable, "-m", "lapsim.warmup"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            text=True,
            start_new_session=True,  # Ctrl-C reaches the command, which decides
        )
        self.case = ""  # the case it runs, "" when idle

    @property
    def stdout(self) -> IO[str]:
        assert self.process.stdout is not None
        return self.process.stdout

    def give(self, name: str | None) -> None:
        """Run the case ``name`` next; None: no more cases."""
        assert self.process.stdin is not None
        try:
            if name is None:
                self.process.stdin.close()
            else:
                self.process.stdin.write(name + "\n")
                self.process.stdin.flush()
        except OSError:  # it is gone: its answer will say so
            pass
        self.case = name or ""

    def stop(self) -> None:
        self.process.kill()
        self.process.wait()
        self.stdout.close()


def _run_in_workers(names: list[str], count: int) -> tuple[list[Step], list[str]]:
    """The cases ``names`` in ``count`` worker processes, each handed the next case when it
    is free; their steps (in the order of ``names``) and index files."""
    import selectors

    from lapsim import interrupt

    workers = [_Worker() for _ in range(count)]
    hello = [json.loads(w.stdout.readline() or "{}") for w in workers]
    if not all(h.get("ready") for h in hello):  # no safe way to save in parallel
        for w in workers:
            w.stop()
        return _run_here(names)
    todo = list(names)
    steps: dict[str, Step] = {}
    files: set[str] = set()
    started = {w: time.perf_counter() for w in workers}
    with selectors.DefaultSelector() as sel:
        for w in workers:
            w.give(todo.pop(0) if todo else None)
            sel.register(w.stdout, selectors.EVENT_READ, w)
        while sel.get_map():
            if interrupt.requested():  # the running cases are dropped; what is cached stays
                break
            for key, _ in sel.select(timeout=0.2):
                w = key.data
                line = w.stdout.readline()
                answer = json.loads(line) if line.strip() else None
                if answer is None or "index_files" in answer:  # done (or dead)
                    if w.case:  # it died while running a case
                        code = w.process.poll()
                        steps[w.case] = Step(
                            w.case,
                            time.perf_counter() - started[w],
                            f"the warm-up process ended (exit code {code})",
                        )
                    files.update(answer["index_files"] if answer else ())
                    sel.unregister(w.stdout)
                    continue
                steps[answer["name"]] = Step(answer["name"], answer["seconds"], answer["error"])
                started[w] = time.perf_counter()
                w.give(todo.pop(0) if todo else None)
    for w in workers:
        w.stop()
    return [steps[n] for n in names if n in steps], sorted(files)


def _lock_cache_saves(lock: Path) -> None:
    """Hold an exclusive lock on ``lock`` across each numba cache save in this process.

    numba's save reads the function's index, adds the entry (naming a data file after the
    entries it has) and writes the index back: two processes saving entries of one function
    at once could lose one, or give two entries one data file. Under the lock each save reads
    the index the other process wrote."""
    from numba.core import caching

    from lapsim._paths import writable

    if not writable(lock.parent):
        raise OSError(f"{lock.parent} cannot be written: no lock for numba's cache saves")
    save = caching.IndexDataCacheFile.save

    def locked_save(self: Any, key: Any, data: Any) -> None:
        with _file_lock(lock):
            save(self, key, data)

    caching.IndexDataCacheFile.save = locked_save  # type: ignore[method-assign]


def _answer(stream: IO[str], data: dict[str, Any]) -> None:
    stream.write(json.dumps(data) + "\n")
    stream.flush()


def _serve() -> None:
    """The worker process: run the cases named on stdin (see :class:`_Worker`)."""
    answers = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # a stray print cannot break the answers
    from lapsim import _jit

    try:
        folder = _jit.load().core.config.CACHE_DIR or tempfile.gettempdir()
        _lock_cache_saves(Path(folder) / "lapsim-save.lock")
    except Exception as exc:  # another numba: the parent runs the cases itself
        _answer(answers, {"ready": False, "error": _one_line(exc)})
        return
    _answer(answers, {"ready": True})
    inputs: Inputs | None = None
    by_name = {c.name: c for c in CASES}
    for line in sys.stdin:
        name = line.strip()
        t0 = time.perf_counter()
        try:
            inputs = inputs or _inputs()
        except Exception as exc:
            step = Step(name, time.perf_counter() - t0, _one_line(exc))
        else:
            step = _run_case(by_name[name], inputs)
        _answer(answers, {"name": name, "seconds": step.seconds, "error": step.error})
    _answer(answers, {"index_files": cache_index_files()})
    answers.close()


if __name__ == "__main__":
    _serve()
