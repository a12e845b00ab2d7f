"""``lapsim setup springs``: the files of one whole run, the setup-study summary, rates that
just stay off the bump stops, and one-line errors."""

from __future__ import annotations

import csv
import json

import pytest

from lapsim.io.vehicle_files import load_vehicle
from lapsim.units import to_si
from tests.cli.test_cli import run_inprocess

STI = "subaru-wrx-sti-2010"


def _springs(monkeypatch, capsys, out, *args):
    return run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "springs",
        "--track",
        "small_track",
        "--car",
        STI,
        "--grid",
        "4",
        *args,
        "--out",
        str(out),
    )


def test_setup_springs_writes_a_whole_run(monkeypatch, capsys, tmp_path):
    out = tmp_path / "sp"
    code, stdout, err = _springs(monkeypatch, capsys, out, "--weight-dist", "0.65,55%")
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {
        "evaluations.csv",
        "lap.csv",
        "corners.csv",
        "line.csv",
        "car.toml",
        "summary.json",
        "springs.png",
        "speed.png",
        "travel.png",
        "lapsim-run.json",
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is True and summary["status"] == "converged", summary["message"]
    assert summary["line"] == "mincurv" and summary["line_file"] == "line.csv"
    assert summary["lap_schedule"] in ("own", "the car as it is")
    assert set(summary["optimum"]) == {
        "spring_rate_front_lbf_per_in",
        "spring_rate_rear_lbf_per_in",
        "spring_rate_front_n_per_mm",
        "spring_rate_rear_n_per_mm",
        "weight_dist_front",
    }
    assert summary["optimum"]["weight_dist_front"] == pytest.approx(0.65)
    assert summary["baseline"]["spring_rate_front_lbf_per_in"] == pytest.approx(220.0)
    assert summary["baseline"]["bottoms_out"] is False
    assert [w["weight_dist_front"] for w in summary["weights"]] == pytest.approx([0.65, 0.55])
    for w in summary["weights"]:
        # the least stiffness off the bump stops: one axle just touches its stop
        margin = min(w["bump_left_front_m"], w["bump_left_rear_m"])
        assert 0.0 <= margin < 1e-4
        assert len(w["guesses"]) == 5 and all(g["feasible"] for g in w["guesses"])
    with open(out / "evaluations.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == summary["evaluations"]
    # the car file written holds the springs found, at the weight distribution studied
    car = load_vehicle(out / "car.toml")
    assert car.suspension is not None
    assert car.suspension.spring_rate_front == pytest.approx(
        to_si(f"{summary['optimum']['spring_rate_front_lbf_per_in']} lbf/in", "N/m", where="t"),
        rel=1e-6,
    )
    assert car.chassis.weight_dist_front == pytest.approx(0.65)
    with open(out / "lap.csv", newline="") as handle:
        lap = list(csv.DictReader(handle))
    # lap.csv is the lap of the optimum: its bump margin is the optimum weight's
    found = summary["weights"][0]
    assert found["weight_dist_front"] == pytest.approx(summary["optimum"]["weight_dist_front"])
    margin = min(found["bump_left_front_m"], found["bump_left_rear_m"])
    assert min(float(r["bump_left_m"]) for r in lap) == pytest.approx(margin, abs=1e-9)
    assert "65% front: converged" in stdout


def test_springs_that_bottom_out_are_said_and_a_softer_bound_is_infeasible(
    monkeypatch, capsys, tmp_path
):
    out = tmp_path / "soft"
    code, stdout, err = _springs(
        monkeypatch,
        capsys,
        out,
        "--set",
        "suspension.spring_rate_front=40lbf/in",
        "--bounds-front",
        "20lbf/in,60lbf/in",
        "--bounds-rear",
        "20lbf/in,60lbf/in",
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["baseline"]["bottoms_out"] is True
    assert summary["status"] == "infeasible" and summary["success"] is False
    assert summary["optimum"] is None
    assert "the car's own springs bottom out" in summary["message"]
    assert "no rates within the bounds keep the suspension off the bump stops" in stdout


def test_the_fastest_lap_objective_is_no_slower_than_the_least_stiffness(
    monkeypatch, capsys, tmp_path
):
    runs = {}
    for goal in ("stiffness", "lap-time"):
        code, _, err = _springs(monkeypatch, capsys, tmp_path / goal, "--objective", goal)
        assert code == 0, err
        runs[goal] = json.loads((tmp_path / goal / "summary.json").read_text())
    fast, soft = runs["lap-time"]["weights"][0], runs["stiffness"]["weights"][0]
    assert fast["lap_time_s"] <= soft["lap_time_s"]
    assert min(fast["bump_left_front_m"], fast["bump_left_rear_m"]) >= 0.0
    stiff = sum(fast["optimum"][f"spring_rate_{a}_lbf_per_in"] for a in ("front", "rear"))
    least = sum(soft["optimum"][f"spring_rate_{a}_lbf_per_in"] for a in ("front", "rear"))
    assert least <= stiff


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--objective", "comfort"], "--objective 'comfort': expected one of stiffness, lap-time"),
        (["--weight-dist", "1.2"], "--weight-dist '1.2': expected a front share of 0.05 to 0.95"),
        (["--weight-dist", "0.6,,0.5"], "--weight-dist '0.6,,0.5': expected 1 to 20"),
        (["--bounds-front", "300lbf/in"], "--bounds-front '300lbf/in': expected two spring"),
        (["--bounds-rear", "300lbf/in,100lbf/in"], "expected 0 < LO < HI"),
        (["--guesses", "200lbf/in"], "--guesses '200lbf/in': expected two spring rates"),
        (["--guesses", "2kg:3kg"], "--guesses"),
        (["--guesses", "1000lbf/in:100lbf/in"], "starting guess 1000.0 lbf/in"),
        (["--grid", "1"], "--grid 1: expected 2 to 101"),
        (["--workers", "0"], "--workers 0: expected 1 to 256"),
    ],
)
def test_bad_options_are_one_line_errors(monkeypatch, capsys, tmp_path, args, message):
    code, _, err = _springs(monkeypatch, capsys, tmp_path / "x", *args)
    assert code != 0
    assert message in err
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_a_car_without_a_suspension_is_a_one_line_error(monkeypatch, capsys, tmp_path):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "setup",
        "springs",
        "--track",
        "small_track",
        "--car",
        "fsae",
        "--out",
        str(tmp_path / "x"),
    )
    assert code != 0
    assert "no [suspension]" in err and "Traceback" not in err
