"""``lapsim setup tire-pressure``: the files of one whole run, the setup-study summary, and
one-line errors for bad pressures."""

from __future__ import annotations

import csv
import json

import pytest

from tests.cli.test_cli import run_inprocess


def test_setup_tire_pressure_writes_a_whole_run(monkeypatch, capsys, tmp_path):
    out = tmp_path / "tp"
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "tire-pressure",
        "--track",
        "small_track",
        "--car",
        "subaru-wrx-sti-2010",
        "--guesses",
        "20psi,150kPa",
        "--out",
        str(out),
    )
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {
        "evaluations.csv",
        "lap.csv",
        "corners.csv",
        "line.csv",
        "car.toml",
        "summary.json",
        "pressure.png",
        "speed.png",
        "lapsim-run.json",
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is True and summary["status"] == "converged"
    assert summary["line"] == "mincurv" and summary["line_file"] == "line.csv"
    assert summary["lap_schedule"] in ("own", "the car as it is")
    assert set(summary["optimum"]) == {"pressure_psi", "pressure_kpa"}
    assert summary["baseline"]["pressure_psi"] == pytest.approx(32.0)
    assert [g["guess_psi"] for g in summary["guesses"]] == pytest.approx([20.0, 21.7557], rel=1e-4)
    assert summary["lap_time_s"] <= summary["baseline_lap_time_s"]
    with open(out / "evaluations.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == summary["evaluations"]
    assert min(float(r["lap_time_s"]) for r in rows) == pytest.approx(summary["lap_time_s"])
    assert "small_track" in stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--guesses", "20psi,,30psi"], "--guesses '20psi,,30psi': expected pressures"),
        (["--bounds", "30psi"], "--bounds '30psi': expected 2 pressures"),
        (["--bounds", "30psi,20psi"], "the first pressure must be below the second"),
        (["--guesses", "50psi"], "starting guess 50 psi: expected a pressure from 17 psi"),
        (["--guesses", "20kg"], "--guesses"),
        (["--guesses", "17psi", "--bounds", "20psi,30psi"], "17 psi is outside --bounds"),
    ],
)
def test_bad_pressures_are_one_line_errors(monkeypatch, capsys, tmp_path, args, message):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "tire-pressure",
        "--track",
        "small_track",
        "--car",
        "subaru-wrx-sti-2010",
        *args,
        "--out",
        str(tmp_path / "x"),
    )
    assert code != 0
    assert message in err
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_per_axle_pressures_are_optimized_front_and_rear(monkeypatch, capsys, tmp_path):
    out = tmp_path / "axles"
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "tire-pressure",
        "--track",
        "small_track",
        "--car",
        "subaru-wrx-sti-2010",
        "--set",
        "tire.pressure_rear=30psi",
        "--guesses",
        "20psi:34psi,26psi",
        "--out",
        str(out),
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["per_axle"] is True and summary["status"] == "converged", summary["message"]
    assert set(summary["optimum"]) == {
        "pressure_front_psi",
        "pressure_front_kpa",
        "pressure_rear_psi",
        "pressure_rear_kpa",
    }
    assert summary["baseline"]["pressure_front_psi"] == pytest.approx(32.0)
    assert summary["baseline"]["pressure_rear_psi"] == pytest.approx(30.0)
    guessed = [(g["guess_front_psi"], g["guess_rear_psi"]) for g in summary["guesses"]]
    assert [x for pair in guessed for x in pair] == pytest.approx([20.0, 34.0, 26.0, 26.0])
    assert summary["lap_time_s"] <= summary["baseline_lap_time_s"]
    with open(out / "evaluations.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == summary["evaluations"]
    assert min(float(r["lap_time_s"]) for r in rows) == pytest.approx(summary["lap_time_s"])
    car = (out / "car.toml").read_text()
    assert "pressure_rear" in car
    assert (out / "pressure.png").exists()
    assert "at 32/30 psi" in stdout  # the car's own pair


def test_pairs_for_a_car_with_one_pressure_are_a_one_line_error(monkeypatch, capsys, tmp_path):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "tire-pressure",
        "--track",
        "small_track",
        "--car",
        "subaru-wrx-sti-2010",
        "--guesses",
        "20psi:30psi",
        "--out",
        str(tmp_path / "x"),
    )
    assert code != 0
    assert "FRONT:REAR pairs are for a car with per-axle pressures" in err
    assert not (tmp_path / "x").exists()
