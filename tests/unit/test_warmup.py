"""The warm-up's bookkeeping: when the cache counts as cold, where the marker goes, when the
first use warms up by itself. Nothing here compiles: the warm-up itself is replaced by a stub.
"""

from __future__ import annotations

import json
import os
import sys
import time
import types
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
    for name in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT", warmup.ENV_SWITCH, "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def report(seconds: float = 3.0, *, interrupted: bool = False, error: str = ""):
    return warmup.WarmupReport((warmup.Step("simulate", seconds, error),), seconds, interrupted)


def test_every_method_is_warmed_up():
    assert set(warmup.METHODS) == set(METHOD_NAMES)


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
    warmup.write_marker(marker, "key-1", report(), [], 3.0)
    assert warmup.is_warm(marker, "key-1")
    assert not warmup.is_warm(marker, "key-2")  # another version, another module stamp
    index.write_bytes(b"index")
    warmup.write_marker(marker, "key-1", report(), [str(index)], 3.0)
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


def test_no_writable_cache_at_all_points_numba_at_a_temporary_folder(clean_env):
    config = types.SimpleNamespace(CACHE_DIR="")  # numba's config, if numba is imported
    clean_env.setitem(sys.modules, "numba.core.config", config)
    clean_env.setenv("NUMBA_CACHE_DIR", "")  # restored after the test
    clean_env.setattr(warmup, "writable", lambda d: False)
    warmup.ensure_cache_location()
    assert "lapsim-numba-cache" in os.environ["NUMBA_CACHE_DIR"]
    assert os.environ["NUMBA_CACHE_DIR"] == config.CACHE_DIR


def test_first_use_warms_up_by_itself_only_in_an_installed_copy(package, clean_env):
    assert warmup.auto_enabled(package)  # site/lapsim: an installed copy
    (package.parent / "pyproject.toml").write_text("")  # a source checkout (flat layout)
    assert warmup.in_source_checkout(package)
    assert not warmup.auto_enabled(package)
    clean_env.setenv(warmup.ENV_SWITCH, "1")
    assert warmup.auto_enabled(package)
    clean_env.setenv(warmup.ENV_SWITCH, "0")
    (package.parent / "pyproject.toml").unlink()
    assert not warmup.auto_enabled(package)
    clean_env.delenv(warmup.ENV_SWITCH)
    clean_env.setenv("NUMBA_DISABLE_JIT", "1")
    assert not warmup.auto_enabled(package)


def test_the_repository_itself_is_a_source_checkout():
    assert warmup.in_source_checkout()


@pytest.fixture
def stubbed(clean_env, tmp_path):
    """ensure_warm with the warm-up replaced by a stub that counts its calls."""
    calls = []
    marker = tmp_path / "cache" / warmup.MARKER_NAME
    clean_env.setattr(warmup, "auto_enabled", lambda package_dir=None: True)
    clean_env.setattr(warmup, "marker_path", lambda package_dir=None: marker)
    clean_env.setattr(warmup, "fingerprint", lambda package_dir=None: "key-1")
    clean_env.setattr(warmup, "cache_index_files", lambda: [])

    def fake_warm_up(methods=None):
        calls.append(methods)
        return report(12.5)

    clean_env.setattr(warmup, "warm_up", fake_warm_up)
    return calls, marker


def test_a_cold_cache_is_warmed_up_once_with_one_line_said(stubbed):
    calls, marker = stubbed
    said: list[str] = []
    first = warmup.ensure_warm(notify=said.append)
    assert first is not None and len(calls) == 1
    assert said == [warmup.message(warmup.DEFAULT_SECONDS)]
    assert said[0].startswith("compiling lapsim's kernels once (about ")
    assert json.loads(marker.read_text())["key"] == "key-1"
    assert warmup.ensure_warm(notify=said.append) is None  # warm now: nothing more
    assert len(calls) == 1 and len(said) == 1


def test_an_interrupted_warm_up_is_not_recorded(stubbed, monkeypatch):
    _, marker = stubbed
    monkeypatch.setattr(warmup, "warm_up", lambda methods=None: report(interrupted=True))
    result = warmup.ensure_warm(notify=lambda text: None)
    assert result is not None and result.interrupted
    assert not marker.exists()


def test_no_warm_up_when_switched_off_or_nowhere_to_record_it(stubbed, monkeypatch):
    calls, _ = stubbed
    monkeypatch.setattr(warmup, "auto_enabled", lambda package_dir=None: False)
    assert warmup.ensure_warm(notify=lambda text: None) is None
    monkeypatch.setattr(warmup, "auto_enabled", lambda package_dir=None: True)
    monkeypatch.setattr(warmup, "marker_path", lambda package_dir=None: None)
    assert warmup.ensure_warm(notify=lambda text: None) is None
    assert calls == []


def test_the_announced_time_is_the_last_compile_measured(stubbed, tmp_path, monkeypatch):
    _, marker = stubbed
    index = tmp_path / "cache" / "kernel.simulate-704.py311.nbi"
    index.parent.mkdir(parents=True)
    index.write_bytes(b"index")
    monkeypatch.setattr(warmup, "cache_index_files", lambda: [str(index)])
    warmup.run(force=True)  # the index is written "now": the run compiled
    assert warmup.estimate_seconds(marker) == 12.5
    old = time.time() - 3600
    os.utime(index, (old, old))  # nothing compiled in the next run: keep the estimate
    monkeypatch.setattr(warmup, "warm_up", lambda methods=None: report(1.0))
    warmup.run(force=True)
    assert warmup.estimate_seconds(marker) == 12.5
    assert warmup.estimate_seconds(tmp_path / "missing.json") == warmup.DEFAULT_SECONDS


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

    monkeypatch.setattr(
        warmup, "warm_up", lambda methods=None: report(error="RuntimeError: broken")
    )
    monkeypatch.setattr("sys.argv", ["lapsim", "warmup", "--force"])
    with pytest.raises(SystemExit) as exc:
        main()
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert "warm-up of simulate failed: RuntimeError: broken" in err
