"""``--gears optimal`` on every study command: each car's own schedule is its least-time one
(the lap of the car as it is is the lap simulation's on that schedule), ``summary.json`` has
``gears``, the headline says ``(optimal gears)``; on short courses so that they stay quick
(the FSAE car; the STI where a study needs a suspension or a tyre grip surface; no open
course: the programme takes about 10 s on one today, against 0.3-0.6 s on these)."""

from __future__ import annotations

import csv
import json

import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from tests.cli.test_cli import run_inprocess

STI = "subaru-wrx-sti-2010"


def _optimal_lap(track: str, car: str) -> float:
    """The lap time of ``car`` on the centre line of ``track`` on its least-time schedule."""
    return simulate_lap(load_track(track), load_vehicle(car), gears="optimal").lap_time


def _run(monkeypatch, capsys, out, *args):
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        *args,
        "--line",
        "centerline",
        "--gears",
        "optimal",
        "--no-plots",
        "--out",
        str(out),
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["gears"] == "optimal"
    assert " on the centre line (optimal gears)" in stdout
    return summary, stdout


def test_sensitivity_drives_each_car_on_its_least_time_schedule(monkeypatch, capsys, tmp_path):
    out = tmp_path / "sens"
    args = ("sensitivity", "--track", "fsg", "--car", "fsae", "--param", "engine.power=+1%")
    summary, _ = _run(monkeypatch, capsys, out, *args)
    assert summary["own_schedule_lap_time_s"] == pytest.approx(
        _optimal_lap("fsg", "fsae"), abs=1e-9
    )
    assert summary["lap_time_s"] <= summary["own_schedule_lap_time_s"]
    (row,) = summary["sensitivities"]
    # the more powerful car is not slower, the less powerful not faster
    assert row["lap_time_plus_s"] <= summary["lap_time_s"] + 1e-3
    assert row["lap_time_minus_s"] >= summary["lap_time_s"] - 1e-3


def test_sweep_drives_each_point_on_its_least_time_schedule(monkeypatch, capsys, tmp_path):
    out = tmp_path / "sweep"
    args = ("sweep", "--track", "fsg", "--car", "fsae", "--param", "engine.power=0.99:1.01:0.01")
    summary, _ = _run(monkeypatch, capsys, out, *args)
    with open(out / "sweep.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3
    middle = rows[1]  # the car as it is
    assert float(middle["own_schedule_lap_time_s"]) == pytest.approx(
        _optimal_lap("fsg", "fsae"), abs=1e-6
    )
    times = [float(r["lap_time_s"]) for r in rows]
    assert times[0] >= times[1] - 1e-3 and times[1] >= times[2] - 1e-3  # more power: no slower
    assert summary["baseline_lap_time_s"] == pytest.approx(_optimal_lap("fsg", "fsae"), abs=1e-9)


def test_a_sweep_resumed_with_other_gears_is_refused(monkeypatch, capsys, tmp_path):
    out = tmp_path / "sweep"
    args = ("sweep", "--track", "fsg", "--car", "fsae", "--param", "mass=330kg:340kg:5kg")
    _run(monkeypatch, capsys, out, *args)
    code, _, err = run_inprocess(
        monkeypatch, capsys, *args, "--line", "centerline", "--resume", "--out", str(out)
    )
    assert code == 2
    assert "planned with another --gears (optimal; now driver)" in err


def test_setup_shifts_measures_against_the_least_time_schedule(monkeypatch, capsys, tmp_path):
    out = tmp_path / "shifts"
    summary, _ = _run(
        monkeypatch, capsys, out, "setup", "shifts", "--track", "fsg", "--car", "fsae"
    )
    assert summary["baseline_lap_time_s"] == pytest.approx(_optimal_lap("fsg", "fsae"), abs=1e-9)
    assert summary["lap_time_s"] <= summary["baseline_lap_time_s"]
    assert "faster than the least-time schedule" in summary["message"]


def test_setup_gearing_drives_each_candidate_on_its_least_time_schedule(
    monkeypatch, capsys, tmp_path
):
    out = tmp_path / "gearing"
    summary, _ = _run(
        monkeypatch, capsys, out, "setup", "gearing", "--track", "fsi", "--car", "fsae"
    )
    assert summary["baseline_lap_time_s"] == pytest.approx(_optimal_lap("fsi", "fsae"), abs=1e-9)
    assert summary["lap_time_s"] <= summary["baseline_lap_time_s"]


def test_setup_springs_on_the_least_time_schedule(monkeypatch, capsys, tmp_path):
    out = tmp_path / "springs"
    args = ("setup", "springs", "--track", "small_track", "--car", STI, "--grid", "2")
    summary, _ = _run(monkeypatch, capsys, out, *args, "--guesses", "200lbf/in:180lbf/in")
    assert summary["baseline_lap_time_s"] == pytest.approx(
        _optimal_lap("small_track", STI), abs=1e-9
    )


def test_setup_tire_pressure_on_the_least_time_schedule(monkeypatch, capsys, tmp_path):
    out = tmp_path / "pressure"
    args = ("setup", "tire-pressure", "--track", "small_track", "--car", STI)
    summary, _ = _run(monkeypatch, capsys, out, *args, "--guesses", "30psi")
    assert summary["baseline_lap_time_s"] == pytest.approx(
        _optimal_lap("small_track", STI), abs=1e-9
    )
    assert summary["lap_time_s"] <= summary["baseline_lap_time_s"]


@pytest.mark.parametrize(
    "command",
    [
        ("sensitivity",),
        ("sweep", "--param", "mass=330kg:340kg:5kg"),
        ("setup", "shifts"),
        ("setup", "springs"),
        ("setup", "tire-pressure"),
    ],
)
def test_an_unknown_gears_value_is_a_usage_error_naming_it(monkeypatch, capsys, tmp_path, command):
    out = tmp_path / "x"
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        *command,
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--gears",
        "fastest",
        "--out",
        str(out),
    )
    assert code == 2
    assert "--gears 'fastest': expected one of driver, optimal" in err
    assert not out.exists()
