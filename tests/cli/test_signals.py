"""Real signals to real processes: Ctrl-C (once or twice) and SIGTERM keep the best line, and
two runs on one folder never mix.

Each run is a ``python -m lapsim`` process; the signal goes out a set time after the run has
created its temporary folder (it has parsed its arguments and checked ``--out`` by then). The
assertions hold wherever the signal lands: exit 130, one line on stderr, and either nothing
written (the previous ``--out`` untouched) or one whole run whose summary says interrupted.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from lapsim.io.run_folder import MANIFEST

pytestmark = pytest.mark.filterwarnings("ignore::ResourceWarning")


def start(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "lapsim", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_temp_folder(
    proc: subprocess.Popen, parent: Path, name: str, timeout: float = 60.0
) -> None:
    ends = time.monotonic() + timeout
    while time.monotonic() < ends:
        if list(parent.glob(f".{name}.lapsim-tmp-*")):
            return
        if proc.poll() is not None:
            _, err = proc.communicate()
            raise AssertionError(f"the run ended (exit {proc.returncode}) before it began: {err}")
        time.sleep(0.01)
    raise AssertionError("the run did not start its output folder")


def interrupt(proc: subprocess.Popen, signals: list[int], after: float, gap: float = 0.05):
    time.sleep(after)
    for i, sig in enumerate(signals):
        if i:
            time.sleep(gap)
        if proc.poll() is None:
            proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out, err


def assert_whole_run(folder: Path) -> dict:
    manifest = json.loads((folder / MANIFEST).read_text())
    listed = set(manifest["files"])
    present = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    assert present == listed | {MANIFEST}
    return manifest


def assert_no_strays(parent: Path, keep: set[str]) -> None:
    assert {p.name for p in parent.iterdir()} == keep


SIGNALS = {
    "SIGINT": [signal.SIGINT],
    "SIGINT twice": [signal.SIGINT, signal.SIGINT],
    "SIGTERM": [signal.SIGTERM],
}


RUNS = {  # method, its options, track, car, step, seconds from the start of the run to the signal
    # each run takes several times longer than the signal's delay (measured here, uninterrupted:
    # mincurv 9 s, gates over 40 s, mintime 12 s), so that a faster machine is still inside it
    "mincurv": (
        "mincurv",
        ["--option", "iterations=50", "--option", "tol=1e-12"],
        "Silverstone",
        "formula",
        "1",
        1.6,
    ),
    "gates": ("gates", ["--option", "starts=centre"], "Monza", "formula", "2", 3.0),
    # in the mincurv warm start or IPOPT's point-mass stage, and in the double-track stage
    "mintime-early": (
        "mintime",
        ["--option", "model=load_transfer", "--option", "step=2"],
        "Nuerburgring",
        "tum-research-car",
        "2",
        2.5,
    ),
    "mintime-ipopt": (
        "mintime",
        ["--option", "model=load_transfer", "--option", "step=2"],
        "Nuerburgring",
        "tum-research-car",
        "2",
        5.0,
    ),
}
#: Every run with one of the signals in the default tier, the rest of the matrix in the slow one.
DEFAULT_TIER = {
    ("mincurv", "SIGINT"),
    ("gates", "SIGINT twice"),
    ("mintime-early", "SIGTERM"),
    ("mintime-ipopt", "SIGINT"),
    ("mintime-ipopt", "SIGINT twice"),
}


def tiered(pairs, default):
    return [
        pytest.param(
            *pair, id="-".join(map(str, pair)), marks=() if pair in default else pytest.mark.slow
        )
        for pair in pairs
    ]


@pytest.mark.parametrize(
    ("run", "how"), tiered([(run, how) for run in RUNS for how in SIGNALS], DEFAULT_TIER)
)
def test_an_interrupted_optimization_saves_its_best_line_and_exits_130(tmp_path, run, how):
    method, options, track, car, step, after = RUNS[run]
    out = tmp_path / "run"
    proc = start(
        "optimize",
        "--track",
        track,
        "--car",
        car,
        "--method",
        method,
        *options,
        "--step-m",
        step,
        "--no-plots",
        "--out",
        "run",
        cwd=tmp_path,
    )
    wait_for_temp_folder(proc, tmp_path, "run")
    code, _, err = interrupt(proc, SIGNALS[how], after)
    assert code == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("interrupted"), err
    if run in ("gates", "mintime-ipopt"):  # seconds after loading: inside the method
        assert out.exists(), err
    if out.exists():
        manifest = assert_whole_run(out)
        summary = json.loads((out / "summary.json").read_text())
        assert manifest["status"] == summary["status"] == "interrupted"
        assert summary["success"] is False
        line = pd.read_csv(out / "line.csv")
        assert line["lambda"].between(0.0, 1.0).all() and len(line) > 10
        assert "saved in run" in lines[0]
    else:  # the signal came before the method began: nothing to keep
        assert "nothing written" in lines[0]
    assert_no_strays(tmp_path, {"run"} if out.exists() else set())


@pytest.mark.parametrize(
    ("after", "how"),
    tiered(
        [(after, how) for after in (0.0, 0.6, 1.2) for how in SIGNALS],
        {(0.0, "SIGINT twice"), (0.6, "SIGTERM"), (1.2, "SIGINT")},
    ),
)
def test_an_interrupted_simulation_keeps_the_previous_run_or_writes_a_whole_one(
    tmp_path, after, how
):
    out = tmp_path / "run"
    args = (
        "simulate",
        "--track",
        "Monza",
        "--car",
        "subaru-wrx-sti-2010",
        "--step-m",
        "1",
        "--out",
        "run",
    )
    first = subprocess.run(
        [sys.executable, "-m", "lapsim", *args, "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert first.returncode == 0, first.stderr
    before = (out / "lap.csv").read_bytes()
    proc = start(*args, cwd=tmp_path)
    wait_for_temp_folder(proc, tmp_path, "run")
    code, _, err = interrupt(proc, SIGNALS[how], after)
    lines = err.strip().splitlines()
    manifest = assert_whole_run(out)
    if code == 0:  # the run ended before the signal: a whole new run, nothing said
        assert not lines and manifest["status"] == "complete", err
        return
    assert len(lines) == 1 and "Traceback" not in err, err
    assert code == 130, err
    if "had done its work" in lines[0]:  # the signal came after the new run was in place
        assert manifest["status"] == "complete"
        return
    if "nothing written" in lines[0]:
        assert (out / "lap.csv").read_bytes() == before
        assert manifest["status"] == "complete"
    else:
        assert manifest["status"] == "interrupted" and (out / "speed.png").exists()
    assert_no_strays(tmp_path, {"run"})


def test_two_runs_on_one_folder_never_mix(tmp_path):
    args = ["-m", "lapsim", "simulate", "--track", "fsg", "--car", "fsae", "--out", "run"]
    for trial in range(4):
        mass = ["--set", f"mass={200 + 15 * trial}kg"]  # 0.3 s or more faster
        procs = [
            subprocess.Popen(
                [sys.executable, *args, *extra],
                cwd=tmp_path,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for extra in (mass, [])
        ]
        results = [(p.wait(timeout=120), p.communicate()) for p in procs]
        codes = sorted(code for code, _ in results)
        assert codes in ([0, 0], [0, 2]), results
        for code, (_, err) in results:
            if code == 2:
                assert "another lapsim run is writing" in err and len(err.splitlines()) == 1
        out = tmp_path / "run"
        assert_whole_run(out)
        summary = json.loads((out / "summary.json").read_text())
        lap = pd.read_csv(out / "lap.csv")
        assert summary["n_points"] == len(lap)
        # the summary and the lap are of one run: the lap ends one 0.5 m step before its time
        assert 0.0 < summary["lap_time_s"] - float(lap["time_s"].iloc[-1]) < 0.06
        assert_no_strays(tmp_path, {"run"})


def test_a_killed_run_leaves_the_previous_one_and_the_next_run_cleans_up(tmp_path):
    args = ["-m", "lapsim", "simulate", "--track", "Monza", "--car", "formula", "--out", "run"]
    first = subprocess.run(
        [sys.executable, *args, "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert first.returncode == 0, first.stderr
    before = (tmp_path / "run" / "lap.csv").read_bytes()
    proc = start(*args[2:], cwd=tmp_path)
    wait_for_temp_folder(proc, tmp_path, "run")
    time.sleep(0.5)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    assert (tmp_path / "run" / "lap.csv").read_bytes() == before
    again = subprocess.run(
        [sys.executable, *args, "--no-plots"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 0, again.stderr
    assert_whole_run(tmp_path / "run")
    assert_no_strays(tmp_path, {"run"})
