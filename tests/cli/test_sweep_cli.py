"""``lapsim sweep``: the files of one whole run, the table and the summary, one-line errors."""

from __future__ import annotations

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
