"""``lapsim sensitivity``: the files of one whole run, the table's columns and the summary,
and one-line errors for bad parameters."""

from __future__ import annotations

import csv
import json
import math

import pytest

from tests.cli.test_cli import run_inprocess

COLUMNS = ["param", "step", "lap_time_minus_s", "lap_time_plus_s", "sensitivity_s_per_step"]


def test_sensitivity_writes_the_table_the_evaluations_the_summary_and_the_tornado(
    monkeypatch, capsys, tmp_path
):
    out = tmp_path / "sens"
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        "sensitivity",
        "--track",
        "small_track",
        "--car",
        "subaru-wrx-sti-2010",
        "--param",
        "engine.rev_limit=+100rpm",
        "--param",
        "mass=-1%",
        "--out",
        str(out),
    )
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {
        "sensitivity.csv",
        "evaluations.csv",
        "line.csv",
        "summary.json",
        "tornado.png",
        "lapsim-run.json",
    }
    with open(out / "sensitivity.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[: len(COLUMNS)] == COLUMNS
    assert [r["param"] for r in rows] == ["engine.rev_limit", "mass"]
    for r in rows:
        minus, plus = float(r["lap_time_minus_s"]), float(r["lap_time_plus_s"])
        # (the lap times are written to the microsecond, the sensitivity from the full ones)
        assert float(r["sensitivity_s_per_step"]) == pytest.approx(0.5 * (plus - minus), abs=1e-6)
    assert rows[1]["value_minus"] == "1631.15 kg" and rows[1]["value_plus"] == "1598.85 kg"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["success"] is True
    assert summary["baseline_lap_time_s"] == summary["lap_time_s"] > 0
    assert summary["evaluations"] == 5
    # the mincurv line of the car as it is, optimized once and kept in the run
    assert summary["line"] == "mincurv" and summary["line_file"] == "line.csv"
    assert summary["line_status"] == "converged"
    assert summary["lap_time_s"] <= summary["own_schedule_lap_time_s"]
    assert summary["schedules_shared"]["laps"] >= 5
    assert [s["param"] for s in summary["sensitivities"]] == ["engine.rev_limit", "mass"]
    with open(out / "evaluations.csv", newline="") as handle:
        evaluations = list(csv.DictReader(handle))
    assert len(evaluations) == 5 and evaluations[0]["param"] == "(car as it is)"
    assert math.isclose(float(evaluations[0]["lap_time_s"]), summary["lap_time_s"], rel_tol=1e-9)
    assert {"schedule", "own_schedule_lap_time_s"} <= set(evaluations[0])
    for e in evaluations:
        assert float(e["lap_time_s"]) <= float(e["own_schedule_lap_time_s"])
    assert "mass" in stdout and "s/lap" in stdout
    assert (
        "small_track / Subaru Impreza WRX STI (2010, US) on the mincurv line (driver gears):"
        in stdout
    )


def test_sensitivity_on_the_centre_line_says_so(monkeypatch, capsys, tmp_path):
    out = tmp_path / "sens"
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        "sensitivity",
        "--track",
        "small_track",
        "--car",
        "fsae",
        "--param",
        "mass=-1%",
        "--line",
        "centerline",
        "--out",
        str(out),
        "--no-plots",
    )
    assert code == 0, err
    assert "line.csv" not in {p.name for p in out.iterdir()}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["line"] == "centerline"
    assert summary["line_description"] == "the centre line"
    assert " on the centre line (driver gears): base lap" in stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--param", "engine.rev_limt=+1"], ["no field 'rev_limt'"]),
        (["--param", "mass=5kg"], ["signed step"]),
        (["--param", "mass"], ["PATH=STEP"]),
        (["--reoptimize-line", "fastest"], ["not a method", "mincurv"]),
        (["--reoptimize-line", "mincurv", "--line", "x.csv"], ["exclude each other"]),
        (["--line", "nothere.csv"], ["nothere.csv"]),
        (["--param", "engine.rev_limit=+100rpm"], ["13000 rpm", "invalid car"]),  # fsae table
    ],
)
def test_bad_input_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path, args, words):
    out = tmp_path / "sens"
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "sensitivity",
        "--track",
        "small_track",
        "--car",
        "fsae",
        *args,
        "--out",
        str(out),
        "--no-plots",
    )
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for word in words:
        assert word in lines[0]
    assert not out.exists()


@pytest.mark.slow  # the exact programme on fsg: about a minute of CPU
def test_setup_shifts_writes_one_whole_study(monkeypatch, capsys, tmp_path):
    out = tmp_path / "shifts"
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "shifts",
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--out",
        str(out),
    )
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {
        "shifts.csv",
        "evaluations.csv",
        "lap.csv",
        "corners.csv",
        "line.csv",
        "summary.json",
        "shift_gains.png",
        "speed.png",
        "lapsim-run.json",
    }
    summary = json.loads((out / "summary.json").read_text())
    for key in ("optimum", "lap_time_s", "baseline_lap_time_s", "success", "status", "message"):
        assert key in summary
    assert summary["status"] == "complete" and summary["success"] is True
    assert summary["lap_time_s"] <= summary["baseline_lap_time_s"]
    assert summary["lap_time_s"] == min(summary["candidates_lap_time_s"].values())
    with open(out / "shifts.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == summary["shifts"] == len(summary["optimum"]["shift_points_m"])
    assert [float(r["location_m"]) for r in rows] == pytest.approx(
        summary["optimum"]["shift_points_m"]
    )
    assert list(rows[0])[:5] == ["shift", "location_m", "from_gear", "to_gear", "steps_moved"]
    with open(out / "lap.csv", newline="") as handle:
        lap = list(csv.DictReader(handle))
    assert float(lap[-1]["time_s"]) < summary["lap_time_s"]
    assert "gained" in stdout and "fsg / " in stdout and " on the mincurv line:" in stdout
    assert summary["line"] == "mincurv"


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--method", "fastest"], ["--method 'fastest'", "local, global, both"]),
        (["--optimize-line", "fastest"], ["not a method"]),
        (["--optimize-line", "mincurv", "--line", "x.csv"], ["exclude each other"]),
        (["--line", ""], ["--line is empty"]),
    ],
)
def test_setup_shifts_bad_input_is_one_line(monkeypatch, capsys, tmp_path, args, words):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "shifts",
        "--track",
        "fsg",
        "--car",
        "fsae",
        *args,
        "--out",
        str(tmp_path / "o"),
    )
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    for word in words:
        assert word in lines[0]


def test_setup_gearing_writes_one_whole_study(monkeypatch, capsys, tmp_path):
    out = tmp_path / "gearing"
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "gearing",
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--gears",
        "driver",
        "--out",
        str(out),
    )
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {
        "evaluations.csv",
        "lap.csv",
        "corners.csv",
        "line.csv",
        "summary.json",
        "car.toml",
        "gearing.png",
        "speed.png",
        "lapsim-run.json",
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["success"] is True
    assert summary["lap_time_s"] <= summary["baseline_lap_time_s"]
    assert set(summary["optimum"]) == {"final_drive", "gear_ratios"}
    from lapsim.io.vehicle_files import load_vehicle

    found = load_vehicle(out / "car.toml")  # the car found loads as a car file
    assert found.transmission.final_drive == pytest.approx(summary["optimum"]["final_drive"])
    assert "final drive" in stdout and " on the mincurv line (driver gears):" in stdout
    assert summary["gears"] == "driver"
    assert summary["line"] == "mincurv" and summary["lap_schedule"] in ("own", "the car as it is")


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--bounds", "0"], ["--bounds", "30%"]),
        (["--min-top-speed", "300kg"], ["--min-top-speed", "speed"]),
        (["--min-top-speed", "300km/h"], ["below the minimum top speed"]),
        (["--gears", "best"], ["--gears 'best'", "driver, heuristic, optimal"]),
        (["--schedule", "best"], ["--schedule 'best'", "now --gears"]),
        (["--schedule", "optimal"], ["--schedule optimal is now --gears heuristic"]),
    ],
)
def test_setup_gearing_bad_input_is_one_line(monkeypatch, capsys, tmp_path, args, words):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "gearing",
        "--track",
        "fsg",
        "--car",
        "fsae",
        *args,
        "--out",
        str(tmp_path / "o"),
        "--no-plots",
    )
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    for word in words:
        assert word in lines[0]
