"""``lapsim sweep``: the files of one whole run, the table and the summary, one-line errors."""

from __future__ import annotations

import contextlib
import csv
import json

import pytest

from tests.cli.test_cli import run_inprocess


def test_sweep_writes_the_table_the_summary_and_the_plot(monkeypatch, capsys, tmp_path):
    out = tmp_path / "sweep"
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        "sweep",
        "--track",
        "small_track",
        "--car",
        "subaru-wrx-sti-2010",
        "--param",
        "tire.pressure=20psi:35psi:5psi",
        "--param",
        "mass=1400kg:1600kg:100kg",
        "--out",
        str(out),
    )
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {
        "sweep.csv",
        "sweep-state.json",
        "line.csv",
        "summary.json",
        "sweep.png",
        "lapsim-run.json",
    }
    with open(out / "sweep.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 12
    assert list(rows[0])[:4] == ["point", "tire.pressure_psi", "mass_kg", "lap_time_s"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["design"] == "grid" and summary["points_run"] == 12
    assert summary["success"] is True and summary["status"] == "complete"
    best = min(rows, key=lambda r: float(r["lap_time_s"]))
    assert summary["optimum"] == {
        "tire.pressure_psi": pytest.approx(float(best["tire.pressure_psi"])),
        "mass_kg": pytest.approx(float(best["mass_kg"])),
    }
    assert [s["param"] for s in summary["sensitivities"]] == ["tire.pressure", "mass"]
    assert "best:" in stdout
    # on the mincurv line of the car as it is, each point the fastest over the schedules shared
    assert summary["line"] == "mincurv" and summary["line_file"] == "line.csv"
    assert " on the mincurv line (driver gears): 12 of 12 points" in stdout
    assert list(rows[0])[3:6] == ["lap_time_s", "own_schedule_lap_time_s", "schedule"]
    for r in rows:
        assert float(r["lap_time_s"]) <= float(r["own_schedule_lap_time_s"])
        assert r["schedule"] == "own" or r["schedule"].startswith("point ")
    shared = summary["schedules_shared"]
    assert shared["complete"] is True and shared["refused"] == 0
    assert shared["points_on_other_schedules"] == sum(r["schedule"] != "own" for r in rows)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--param", "mass=1400kg"], "expected PATH=START:STOP:STEP"),
        (
            [
                "--param",
                "mass=1:2:1",
                "--param",
                "tire.pressure=20psi:30psi:5psi",
                "--param",
                "engine.power=0.9:1.1:0.1",
            ],
            "for more, give --samples N",
        ),
        (["--param", "mass=1400kg:1600kg:100kg", "--samples", "0"], "--samples 0: expected 1"),
        (["--param", "mass=1400kg:1600kg:100kg", "--workers", "0"], "--workers 0: expected 1"),
    ],
)
def test_bad_sweeps_are_one_line_errors(monkeypatch, capsys, tmp_path, args, message):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "sweep",
        "--track",
        "small_track",
        "--car",
        "subaru-wrx-sti-2010",
        *args,
        "--out",
        str(tmp_path / "x"),
    )
    assert code != 0
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


# --- resuming: after an interrupt, after a kill; the plan must match ---------------------------

#: 20 points on small_track, 4 of them failed (a rev limit below its peak power speed, 6000
#: rpm, makes an invalid STI).
RESUMABLE = [
    "--track",
    "small_track",
    "--car",
    "subaru-wrx-sti-2010",
    "--param",
    "engine.rev_limit=5800rpm:7000rpm:300rpm",
    "--param",
    "tire.pressure=20psi:35psi:5psi",
    "--no-plots",
]
#: 228 points on Monza, 19 failed: long enough on one thread (2.5 s) to be killed half-way.
KILLABLE = [
    "--track",
    "Monza",
    "--car",
    "subaru-wrx-sti-2010",
    "--param",
    "engine.rev_limit=5950rpm:7050rpm:100rpm",
    "--param",
    "tire.pressure=17psi:35psi:1psi",
    "--no-plots",
]


def _counting_points(monkeypatch) -> list[int]:
    """Count the points run (each is one call of the point task: its lap on its own
    schedule; the sharing rounds that follow are another task's)."""
    from lapsim.studies import sweep as sweep_module

    calls: list[int] = []
    real = sweep_module.PointTask.__call__

    def counted(self, index):
        calls.append(1)
        return real(self, index)

    monkeypatch.setattr(sweep_module.PointTask, "__call__", counted)
    return calls


def _state_rows(folder) -> list[dict]:
    return json.loads((folder / "sweep-state.json").read_text())["rows"]


def _straight(tmp_path_factory, args, points, failed):
    """A sweep run straight through: its sweep.csv and summary.json."""
    out = tmp_path_factory.mktemp("straight") / "sweep"
    with pytest.MonkeyPatch.context() as mp:
        code, _, err = run_inprocess(mp, _Capture(), "sweep", *args, "--out", str(out))
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["points"] == points and summary["points_failed"] == failed
    return (out / "sweep.csv").read_bytes(), summary


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    return _straight(tmp_path_factory, RESUMABLE, 20, 4)


@pytest.fixture(scope="module")
def straight_monza(tmp_path_factory):
    return _straight(tmp_path_factory, KILLABLE, 228, 19)


class _Capture:
    """A stand-in for capsys in a module-scoped fixture (the output is not looked at)."""

    def readouterr(self):
        from types import SimpleNamespace

        return SimpleNamespace(out="", err="")


def test_an_interrupted_sweep_resumes_to_the_straight_run(monkeypatch, capsys, tmp_path, straight):
    from lapsim import interrupt

    out = tmp_path / "sweep"
    asked: list[int] = []

    def stop_after_ten() -> bool:  # Ctrl-C as the tenth point ends
        asked.append(1)
        return len(asked) >= 10

    with monkeypatch.context() as mp:
        mp.setattr(interrupt, "requested", stop_after_ten)
        code, _, err = run_inprocess(
            mp, capsys, "sweep", *RESUMABLE, "--workers", "2", "--out", str(out)
        )
    assert code == 130, err
    assert "--resume runs the rest" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    done = len(_state_rows(out))
    assert 10 <= done < 20 and summary["points_run"] == done

    calls = _counting_points(monkeypatch)
    code, stdout, err = run_inprocess(
        monkeypatch, capsys, "sweep", *RESUMABLE, "--resume", "--out", str(out)
    )
    assert code == 0, err
    assert len(calls) == 20 - done  # only the points not run before
    assert f"{done} of them from the earlier run" in stdout
    assert (out / "sweep.csv").read_bytes() == straight[0]
    assert json.loads((out / "summary.json").read_text()) == straight[1]
    assert {p.name for p in tmp_path.iterdir()} == {"sweep"}  # no temporary folder left


def test_a_killed_sweep_resumes_to_the_straight_run(monkeypatch, capsys, tmp_path, straight_monza):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sweep"
    proc = subprocess.Popen(
        [sys.executable, "-m", "lapsim", "sweep", *KILLABLE, "--workers", "1", "--out", "sweep"],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    # kill it once it has saved some rows (the state is replaced whole, so always readable)
    done = 0
    ends = time.monotonic() + 120
    try:
        while not done and time.monotonic() < ends and proc.poll() is None:
            for state in tmp_path.glob(".sweep.lapsim-tmp-*/sweep-state.json"):
                with contextlib.suppress(OSError, ValueError):
                    done = len(json.loads(state.read_text())["rows"])
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL, f"the run ended by itself: {err}"
    assert not out.exists()
    (partial,) = tmp_path.glob(".sweep.lapsim-tmp-*")
    done = len(_state_rows(partial))  # it may have saved more before the kill landed
    assert 0 < done < 228

    calls = _counting_points(monkeypatch)
    code, stdout, err = run_inprocess(
        monkeypatch, capsys, "sweep", *KILLABLE, "--resume", "--out", str(out)
    )
    assert code == 0, err
    assert len(calls) == 228 - done
    assert f"{done} of them from the earlier run" in stdout
    assert (out / "sweep.csv").read_bytes() == straight_monza[0]
    assert json.loads((out / "summary.json").read_text()) == straight_monza[1]
    assert {p.name for p in tmp_path.iterdir()} == {"sweep"}  # the killed run's folder taken up


def test_a_sweep_interrupted_while_sharing_schedules_resumes_to_the_straight_run(
    monkeypatch, capsys, tmp_path, straight
):
    from lapsim import interrupt
    from lapsim.studies.sweep_state import StateWriter

    out = tmp_path / "sweep"
    rounds: list[int] = []
    real = StateWriter.shared

    def shared(self, progress, rows):  # Ctrl-C as the first round of sharing ends
        real(self, progress, rows)
        rounds.append(1)

    with monkeypatch.context() as mp:
        mp.setattr(StateWriter, "shared", shared)
        mp.setattr(interrupt, "requested", lambda: bool(rounds))
        code, _, err = run_inprocess(
            mp, capsys, "sweep", *RESUMABLE, "--workers", "1", "--out", str(out)
        )
    assert code == 130, err
    state = json.loads((out / "sweep-state.json").read_text())
    assert straight[1]["schedules_shared"]["rounds"] >= 2  # so it stopped half-way
    assert len(state["rows"]) == 20 and state["sharing"]["rounds"] == 1
    assert not state["sharing"]["complete"]
    assert all(r["gears"] for r in state["rows"] if r["status"] == "ok")
    calls = _counting_points(monkeypatch)
    code, _, err = run_inprocess(
        monkeypatch, capsys, "sweep", *RESUMABLE, "--resume", "--out", str(out)
    )
    assert code == 0, err
    assert not calls  # every point had run: only the rounds go on
    assert (out / "sweep.csv").read_bytes() == straight[0]
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed == straight[1]


def test_a_resumed_sweep_drives_the_line_it_saved(monkeypatch, capsys, tmp_path):
    """The mincurv line optimized by the first run is taken from its state, not again."""
    from lapsim import interrupt
    from lapsim.optimize import api

    out = tmp_path / "sweep"
    asked: list[int] = []
    with monkeypatch.context() as mp:
        mp.setattr(interrupt, "requested", lambda: asked.append(1) or len(asked) >= 5)
        code, _, err = run_inprocess(mp, capsys, "sweep", *RESUMABLE, "--out", str(out))
    assert code == 130, err
    line_csv = (out / "line.csv").read_bytes()

    def no_optimizer(*args, **kwargs):
        raise AssertionError("the line was optimized again")

    monkeypatch.setattr(api, "optimize_line", no_optimizer)
    code, _, err = run_inprocess(
        monkeypatch, capsys, "sweep", *RESUMABLE, "--resume", "--out", str(out)
    )
    assert code == 0, err
    assert (out / "line.csv").read_bytes() == line_csv


def test_a_resume_with_another_plan_is_refused_and_changes_nothing(monkeypatch, capsys, tmp_path):
    out = tmp_path / "sweep"
    code, _, err = run_inprocess(monkeypatch, capsys, "sweep", *RESUMABLE, "--out", str(out))
    assert code == 0, err
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for changed, flag in [
        (["--param", "tire.pressure=20psi:35psi:3psi"], "--param"),
        (["--set", "mass=1400kg"], "--car/--set (the car's fields)"),
        (["--step-m", "0.75"], "--step-m"),
        (["--line", "centerline"], "--line"),
    ]:
        args = [*RESUMABLE, *changed]
        if changed[0] == "--param":
            args = [*RESUMABLE[:6], *changed, "--no-plots"]
        code, _, err = run_inprocess(
            monkeypatch, capsys, "sweep", *args, "--resume", "--out", str(out)
        )
        assert code != 0 and "Traceback" not in err, changed
        assert f"was planned with another {flag}" in err, err
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_resume_without_an_earlier_sweep_runs_every_point(monkeypatch, capsys, tmp_path, straight):
    out = tmp_path / "sweep"
    code, _, err = run_inprocess(
        monkeypatch, capsys, "sweep", *RESUMABLE, "--resume", "--out", str(out)
    )
    assert code == 0, err
    assert "no earlier sweep" in err
    assert (out / "sweep.csv").read_bytes() == straight[0]
