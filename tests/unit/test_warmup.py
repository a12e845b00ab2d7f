"""The warm-up's bookkeeping: when the cache counts as cold, where the marker goes, what the
command says; importing lapsim compiles nothing. Nothing here compiles: the warm-up itself is
replaced by a stub (the slow test at the end runs a whole warm-up from an empty cache).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lapsim import _paths, warmup
from lapsim.optimize.methods import METHOD_NAMES


@pytest.fixture
def package(tmp_path) -> Path:
    """A stand-in package folder with two modules and data that does not count."""
    pkg = tmp_path / "site" / "lapsim"
    (pkg / "simulate").mkdir(parents=True)
    (pkg / "data").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "simulate" / "kernel.py").write_text("x = 1\n")
    (pkg / "data" / "track.py").write_text("not a module of the package\n")
    return pkg


@pytest.fixture
def clean_env(monkeypatch):
    for name in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT", "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def report(seconds: float = 3.0, *, interrupted: bool = False, error: str = "", files=()):
    steps = (warmup.Step("simulate", seconds, error),)
    return warmup.WarmupReport(steps, seconds, interrupted, tuple(files))


def test_every_method_is_warmed_up():
    assert set(warmup.METHODS) == set(METHOD_NAMES)
    names = [case.name for case in warmup.CASES]
    assert len(names) == len(set(names))
    assert {name.split()[0] for name in names} >= set(METHOD_NAMES) | {"simulate"}


def test_fingerprint_follows_the_modules_but_not_the_data(package, clean_env):
    key = warmup.fingerprint(package)
    assert warmup.fingerprint(package) == key
    (package / "data" / "track.py").write_text("changed\n")
    assert warmup.fingerprint(package) == key
    kernel = package / "simulate" / "kernel.py"
    kernel.write_text("x = 22\n")  # another size
    assert warmup.fingerprint(package) != key
    key = warmup.fingerprint(package)
    st = kernel.stat()
    os.utime(kernel, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))  # same size, newer
    assert warmup.fingerprint(package) != key


def test_fingerprint_follows_numba_cache_dir(package, clean_env, tmp_path):
    key = warmup.fingerprint(package)
    clean_env.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    assert warmup.fingerprint(package) != key


def test_cold_until_a_marker_with_the_same_key_and_its_cache_files(tmp_path):
    marker = tmp_path / "cache" / warmup.MARKER_NAME
    index = tmp_path / "cache" / "kernel.simulate-704.py311.nbi"
    assert not warmup.is_warm(marker, "key-1")  # no marker
    warmup.write_marker(marker, "key-1", report(), 3.0)
    assert warmup.is_warm(marker, "key-1")
    assert not warmup.is_warm(marker, "key-2")  # another version, another module stamp
    index.write_bytes(b"index")
    warmup.write_marker(marker, "key-1", report(files=[str(index)]), 3.0)
    assert warmup.is_warm(marker, "key-1")
    index.unlink()  # the numba cache was deleted: cold again
    assert not warmup.is_warm(marker, "key-1")
    assert not list(marker.parent.glob(".warmup-*"))  # no temporary file left


@pytest.mark.parametrize("content", ["", "{not json", "[1, 2]", '{"key": "key-1"}'])
def test_a_damaged_marker_reads_as_cold(tmp_path, content):
    marker = tmp_path / warmup.MARKER_NAME
    marker.write_text(content)
    assert not warmup.is_warm(marker, "key-1")


def test_the_marker_lives_where_numba_caches(package, clean_env, tmp_path):
    assert warmup.marker_path(package) == package / "__pycache__" / warmup.MARKER_NAME
    clean_env.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    user_dir = warmup.marker_path(package)
    assert user_dir is not None and user_dir.parent == tmp_path / "numba"
    assert user_dir.name.startswith("lapsim-warmup-")


def test_a_read_only_package_puts_the_marker_in_the_user_cache(package, clean_env, tmp_path):
    read_only = package / "__pycache__"
    clean_env.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    clean_env.setattr(_paths, "writable", lambda d: not str(d).startswith(str(read_only)))
    path = warmup.marker_path(package)
    assert path is not None and path.parent == tmp_path / "xdg" / "lapsim"
    clean_env.setattr(_paths, "writable", lambda d: False)
    assert warmup.marker_path(package) is None


@pytest.fixture
def stubbed(clean_env, tmp_path):
    """The command's bookkeeping with the warm-up replaced by a stub that counts its calls
    (and the listings of tracks and cars by one that does nothing)."""
    from lapsim.cli import listings

    calls = []
    marker = tmp_path / "cache" / warmup.MARKER_NAME
    clean_env.setattr(warmup, "marker_path", lambda package_dir=None: marker)
    clean_env.setattr(warmup, "fingerprint", lambda package_dir=None: "key-1")
    clean_env.setattr(listings, "build", lambda: None)

    def fake_warm_up(cases=None, workers=None):
        calls.append(cases)
        return report(12.5)

    clean_env.setattr(warmup, "warm_up", fake_warm_up)
    return calls, marker


def test_a_cold_cache_is_warmed_up_once_with_one_line_said(stubbed):
    calls, marker = stubbed
    said: list[str] = []
    first, path = warmup.run(notify=said.append)
    assert first is not None and len(calls) == 1 and path == marker
    assert said == [warmup.message(warmup.MEASURED_SECONDS)]
    assert said[0].startswith("compiling lapsim's kernels once (about 115 s on ")
    assert json.loads(marker.read_text())["key"] == "key-1"
    assert warmup.run(notify=said.append) == (None, marker)  # warm now: nothing more
    assert len(calls) == 1 and len(said) == 1


def test_an_interrupted_warm_up_is_not_recorded(stubbed, monkeypatch):
    _, marker = stubbed
    monkeypatch.setattr(warmup, "warm_up", lambda: report(interrupted=True))
    result, _ = warmup.run()
    assert result is not None and result.interrupted
    assert not marker.exists()


def test_nowhere_to_record_it_warms_up_every_time(stubbed, monkeypatch):
    calls, _ = stubbed
    monkeypatch.setattr(warmup, "marker_path", lambda package_dir=None: None)
    assert warmup.run()[1] is None and warmup.run()[1] is None
    assert len(calls) == 2


def test_the_announced_time_is_the_last_compile_measured(stubbed, tmp_path, monkeypatch):
    _, marker = stubbed
    index = tmp_path / "cache" / "kernel.simulate-704.py311.nbi"
    index.parent.mkdir(parents=True)
    index.write_bytes(b"index")
    monkeypatch.setattr(warmup, "warm_up", lambda: report(12.5, files=[str(index)]))
    warmup.run(force=True)  # the index is written "now": the run compiled
    assert warmup.estimate_seconds(marker) == 12.5
    old = time.time() - 3600
    os.utime(index, (old, old))  # nothing compiled in the next run: keep the estimate
    monkeypatch.setattr(warmup, "warm_up", lambda: report(1.0, files=[str(index)]))
    warmup.run(force=True)
    assert warmup.estimate_seconds(marker) == 12.5
    assert warmup.estimate_seconds(tmp_path / "missing.json") == warmup.MEASURED_SECONDS


def test_the_command_reports_a_warm_cache_without_compiling(stubbed, monkeypatch, capsys):
    from lapsim.cli import main

    calls, _ = stubbed
    warmup.run()
    assert len(calls) == 1
    monkeypatch.setattr("sys.argv", ["lapsim", "warmup"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 0
    assert "compiled already" in capsys.readouterr().out
    assert len(calls) == 1


def test_a_failed_step_makes_the_command_fail(stubbed, monkeypatch, capsys):
    from lapsim.cli import main

    monkeypatch.setattr(warmup, "warm_up", lambda: report(error="RuntimeError: broken"))
    monkeypatch.setattr("sys.argv", ["lapsim", "warmup", "--force"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert "warm-up of simulate failed: RuntimeError: broken" in err


def test_importing_lapsim_and_its_facade_compiles_nothing():
    """``import lapsim``, ``lapsim.simulate_lap`` and a car load no numba (it is loaded when a
    kernel module is, and numba compiles a kernel only when it is called)."""
    probe = (
        "import sys, lapsim\n"
        "f = lapsim.simulate_lap, lapsim.optimize_line, lapsim.load_vehicle('fsae')\n"
        "print('numba' in sys.modules)\n"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.split() == ["False"], res.stderr


def test_the_cases_run_in_worker_processes_in_their_order():
    """Two worker processes, each handed the next case when it is free; every step comes
    back, in the order of CASES, with the cache index files of what they ran."""
    report = warmup.warm_up(cases=("centerline", "shortest"), workers=2)
    assert [s.name for s in report.steps] == ["shortest", "centerline"]
    assert report.failed == () and not report.interrupted
    assert report.index_files and all(os.path.exists(p) for p in report.index_files)
    with pytest.raises(ValueError, match="bogus"):
        warmup.warm_up(cases=("bogus",))


#: After a warm-up, other inputs than its own (cones, an open course, a turbocharged car
#: with suspension) through every case's public call; prints what numba compiled in each.
REAL_RUNS = """
import json
from lapsim import _jit
from numba.core import event

compiled = []


class Compiles(event.Listener):
    def on_start(self, ev):
        d = ev.data["dispatcher"]
        compiled.append(f"{d.py_func.__module__}.{d.py_func.__name__}{ev.data['args']}")

    def on_end(self, ev):
        pass


_jit.load()
event.register("numba:compile", Compiles())
import lapsim
from lapsim.simulate.drivability import DriverLimits
from lapsim.studies.shifts import heuristic_schedule, optimize_shifts

fsg, skidpad = both = lapsim.load_track("fsg"), lapsim.load_track("skidpad")
sti, fsae = lapsim.load_vehicle("subaru-wrx-sti-2010"), lapsim.load_vehicle("fsae")
runs = {
    "simulate": lambda: [lapsim.simulate_lap(t, sti) for t in both],
    "drivable": lambda: [lapsim.simulate_lap(t, sti, driver=DriverLimits()) for t in both],
    "shifts": lambda: [optimize_shifts(t, sti, max_sweeps=1) for t in both],
    "gearing": lambda: [heuristic_schedule(t, sti) for t in both],
    "optimal gears": lambda: [
        lapsim.simulate_lap(t, sti, gears="optimal", driver=DriverLimits()) for t in both
    ],
    "gates": lambda: lapsim.optimize_line(fsg, fsae, "gates", max_iter=2),
    "mintime": lambda: lapsim.optimize_line(fsg, fsae, "mintime", max_iter=3),
    "mincurv": lambda: lapsim.optimize_line(fsg, fsae, "mincurv"),
    "shortest": lambda: lapsim.optimize_line(fsg, fsae, "shortest"),
    "centerline": lambda: lapsim.optimize_line(fsg, sti, "centerline"),
}
found = {}
for name, run in runs.items():
    run()
    found[name] = list(compiled)
    compiled.clear()
print("COMPILED " + json.dumps(found))
"""


@pytest.mark.slow
def test_after_a_warm_up_from_an_empty_cache_no_first_run_compiles(tmp_path):
    """``lapsim warmup`` from an empty cache, then in a fresh process the first run of every
    method and study on other inputs: numba compiles nothing (each kernel is loaded from the
    cache with the specialization the warm-up compiled). No time is measured here."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    warm = subprocess.run(
        [sys.executable, "-m", "lapsim", "warmup"], capture_output=True, text=True, env=env
    )
    assert warm.returncode == 0, warm.stderr
    res = subprocess.run([sys.executable, "-c", REAL_RUNS], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    found = json.loads(res.stdout.rsplit("COMPILED ", 1)[1])
    assert set(found) >= set(METHOD_NAMES) | {
        "simulate",
        "drivable",
        "shifts",
        "gearing",
        "optimal gears",
    }
    assert {name: names for name, names in found.items() if names} == {}


def test_a_first_run_says_once_on_a_terminal_when_numba_compiles(monkeypatch, capsys):
    """The command line's notice comes with the first compilation of the process (here of a
    function made for the test, so that it is not in the cache), once; not into a pipe."""
    from lapsim import _jit
    from lapsim.cli import running

    running.say_when_compiling()  # stderr is no terminal: nothing registered
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    running.say_when_compiling()
    said: list[str] = []
    _jit.on_first_compile(lambda: said.append("compiled"))

    @_jit.njit
    def plus_one(x):
        return x + 1

    assert plus_one(1) == 2 and plus_one(2.5) == 3.5  # two compilations
    assert said == ["compiled"]
    assert capsys.readouterr().err.splitlines() == [running.COMPILING]
