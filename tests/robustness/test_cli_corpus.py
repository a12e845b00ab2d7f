"""Every case of the robustness corpus, run through the real command line in a subprocess.

Each run must be refused the way a user deserves: exit code 2, nothing on stdout, exactly one
line on stderr that starts with ``error:``, names the file (and the row or field where it
applies), carries no traceback and no terminal control character; nothing is left where
``--out`` points (a prepared ``--out`` target keeps its contents). A run that hangs is killed
after :data:`HANG_GUARD` and fails for its exit code. The runs are made two at a time, once per
session, before the per-case tests read their results.

How quick a refused run is (the CPU time of each, user + system from ``os.wait4``) is measured
by ``benchmarks/bench_inputs.py --corpus``, which runs the corpus with :func:`run_case`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from lapsim.errors import terminal_safe
from tests.robustness import corpus

CASES = corpus.cases()
HANG_GUARD = 60.0  # [s] a run still going after this is killed (a hang, not a slow run)
WORKERS = 2


@dataclass(frozen=True)
class Run:
    code: int
    stdout: str
    stderr: str
    cpu: float  # [s] user + system time (for the benchmark)
    before: dict
    after: dict
    left_behind: list


def snapshot(path: Path) -> dict:
    """Every file and folder under ``path`` (or ``path`` itself) with its bytes, or {}."""
    if not path.exists():
        return {}
    if path.is_file():
        return {".": path.read_bytes()}
    found = {}
    for p in sorted(path.rglob("*")):
        found[str(p.relative_to(path))] = p.read_bytes() if p.is_file() else "<folder>"
    return found


def child_environment() -> dict[str, str]:
    """The environment of the runs: no LAPSIM_DEBUG (it turns errors into tracebacks), and
    byte code cached as usual, so that 200 runs do not each compile lapsim again."""
    drop = ("LAPSIM_DEBUG", "PYTHONDONTWRITEBYTECODE")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env["PYTHONIOENCODING"] = "utf-8"
    return env


def run_case(c: corpus.Case, root: Path) -> Run:
    argv, _, out = corpus.command(c, root)
    where = corpus.run_folder(c, root)
    before = snapshot(out) if c.out is not None else {}
    env = child_environment()
    with (
        open(where.parent / f"{c.id}.stdout", "w+b") as so,
        open(where.parent / f"{c.id}.stderr", "w+b") as se,
    ):
        proc = subprocess.Popen(
            [sys.executable, "-m", "lapsim", *argv],
            stdout=so,
            stderr=se,
            stdin=subprocess.DEVNULL,
            cwd=where,
            env=env,
        )
        guard = threading.Timer(HANG_GUARD, proc.kill)
        guard.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            guard.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)
        so.seek(0)
        se.seek(0)
        stdout = so.read().decode("utf-8", "replace")
        stderr = se.read().decode("utf-8", "replace")
    after = snapshot(out) if c.out is not None else {}
    left = sorted(p.name for p in where.iterdir()) if c.out is None and where.exists() else []
    return Run(
        proc.returncode, stdout, stderr, usage.ru_utime + usage.ru_stime, before, after, left
    )


@pytest.fixture(scope="session")
def corpus_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("corpus")
    corpus.write(root)
    return root


@pytest.fixture(scope="session")
def runs(request, corpus_root) -> dict[str, Run]:
    """The runs of the cases selected in this session, made two at a time."""
    wanted = {
        item.callspec.id
        for item in request.session.items
        if getattr(item, "originalname", "") == "test_refused_with_one_clear_line"
        and hasattr(item, "callspec")
    }
    chosen = [c for c in CASES if c.id in wanted]
    warm = "import lapsim.cli, lapsim.io.vehicle_files, lapsim.io.track_catalog, lapsim.io.cones"
    subprocess.run(
        [sys.executable, "-c", warm], env=child_environment(), check=True, timeout=120
    )  # byte code compiled once, not by every run
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        results = list(pool.map(lambda c: run_case(c, corpus_root), chosen))
    return {c.id: r for c, r in zip(chosen, results, strict=True)}


def _param(c: corpus.Case):
    return pytest.param(c, id=c.id)


def test_the_corpus_is_large_and_varied():
    groups = {c.id.split("-")[0] for c in CASES}
    assert len(CASES) >= 150
    assert {
        "centerline",
        "boundary",
        "fssim",
        "eufs",
        "epfl",
        "car",
        "set",
        "line",
        "option",
        "out",
        "optimize",
    } <= groups


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_refused_with_one_clear_line(case: corpus.Case, runs, corpus_root):
    r = runs[case.id]
    _, expect, out = corpus.command(case, corpus_root)
    detail = f"exit {r.code}; stderr: {r.stderr[:2000]!r}; stdout: {r.stdout[:300]!r}"
    assert r.code == 2, detail
    assert "Traceback" not in r.stderr, detail
    lines = r.stderr.splitlines()
    assert len(lines) == 1, detail
    line = lines[0]
    assert line.startswith("error: "), detail
    assert "\x1b" not in r.stderr + r.stdout, detail
    assert r.stdout == "", detail
    for text in expect:  # as the user sees it: control characters escaped
        assert terminal_safe(text) in line, f"{terminal_safe(text)!r} not in {line!r}"
    if case.out is None:
        assert not out.exists(), f"{out} was left behind"
        assert r.left_behind == [], f"left behind: {r.left_behind}"
    else:
        assert r.after == r.before, f"{out} was changed"
