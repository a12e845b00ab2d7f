"""The command line, run as a user would (a subprocess), and in-process for speed."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest

from lapsim.cli import main
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap

COLUMNS = [
    "distance_m",
    "time_s",
    "x_m",
    "y_m",
    "curvature_1pm",
    "speed_mps",
    "speed_bound_mps",
    "accel_long_mps2",
    "accel_lat_mps2",
    "gear",
    "rpm",
    "throttle",
    "brake",
    "steering_rad",
    "limit",
]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lapsim", *args], capture_output=True, text=True, timeout=300
    )


def run_inprocess(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["lapsim", *args])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_version():
    res = run("--version")
    assert res.returncode == 0
    assert res.stdout.startswith("lapsim 0.")


def test_simulate_writes_lap_summary_and_plots(tmp_path):
    out = tmp_path / "run"
    res = run("simulate", "--track", "Monza", "--car", "subaru-wrx-sti-2010", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    df = pd.read_csv(out / "lap.csv")
    assert list(df.columns[: len(COLUMNS)]) == COLUMNS
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "lap_time_s",
        "track",
        "car",
        "length_m",
        "n_points",
        "sector_times_s",
        "speed_max_mps",
        "speed_min_mps",
    ):
        assert key in summary
    assert summary["n_points"] == len(df)
    assert summary["lap_time_s"] == pytest.approx(sum(summary["sector_times_s"]))
    assert (out / "track_speed.png").stat().st_size > 10_000
    assert (out / "speed.png").stat().st_size > 10_000
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_set_overrides_change_the_result(tmp_path, monkeypatch, capsys):
    base, heavy = tmp_path / "base", tmp_path / "heavy"
    args = ("simulate", "--track", "fsg", "--car", "fsae", "--no-plots")
    sets = ["mass=400kg", "engine.rev_limit=12000rpm"]
    assert run_inprocess(monkeypatch, capsys, *args, "--out", str(base))[0] == 0
    code, _, err = run_inprocess(
        monkeypatch, capsys, *args, "--out", str(heavy), "--set", sets[0], "--set", sets[1]
    )
    assert code == 0, err
    t0 = json.loads((base / "summary.json").read_text())["lap_time_s"]
    t1 = json.loads((heavy / "summary.json").read_text())["lap_time_s"]
    # the same figures as the Python API with the same overrides (JSON keeps every bit)
    track = load_track("fsg")
    assert t0 == simulate_lap(track, load_vehicle("fsae")).lap_time
    assert t1 == simulate_lap(track, load_vehicle("fsae", overrides=sets)).lap_time
    assert t1 > t0 * 1.01


def test_resimulating_a_saved_line_gives_the_same_lap(tmp_path, monkeypatch, capsys):
    first = tmp_path / "a"
    args = ("--track", "Budapest", "--car", "formula", "--no-plots")
    assert run_inprocess(monkeypatch, capsys, "simulate", *args, "--out", str(first))[0] == 0
    lap = pd.read_csv(first / "lap.csv")
    line = tmp_path / "line.csv"
    lap[["distance_m", "x_m", "y_m"]].to_csv(line, index=False)
    second = tmp_path / "b"
    code, _, err = run_inprocess(
        monkeypatch, capsys, "simulate", *args, "--line", str(line), "--out", str(second)
    )
    assert code == 0, err
    t0 = json.loads((first / "summary.json").read_text())["lap_time_s"]
    t1 = json.loads((second / "summary.json").read_text())["lap_time_s"]
    # the line is a spline fitted again through the stations lap.csv keeps, so the lap differs
    # a little (measured at commit 2cce58b: 1.2e-7 of the lap on Budapest, 9.2e-7 on Monza
    # with the same car, 1.2e-8 on fsg with fsae)
    assert t1 == pytest.approx(t0, rel=1e-5)


def test_tracks_and_cars_lists(monkeypatch, capsys):
    code, out, _ = run_inprocess(monkeypatch, capsys, "tracks")
    assert code == 0
    for name in ("Monza", "berlin_2018", "oval"):
        assert name.lower() in out.lower()
    code, out, _ = run_inprocess(monkeypatch, capsys, "cars")
    assert code == 0
    for name in ("subaru-wrx-sti-2010", "fsae", "formula"):
        assert name in out


def test_cars_show_prints_a_file_that_loads_back(tmp_path, monkeypatch, capsys):
    from lapsim.io.vehicle_files import load_vehicle

    code, out, _ = run_inprocess(monkeypatch, capsys, "cars", "--show", "subaru-wrx-sti-2010")
    assert code == 0
    assert "rpm" in out
    f = tmp_path / "sti.toml"
    f.write_text(out)
    assert load_vehicle(f) == load_vehicle("subaru-wrx-sti-2010")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("simulate", "--track", "Nowhere", "--car", "fsae", "--out", "x"), "Nowhere"),
        (("simulate", "--track", "fsg", "--car", "nocar", "--out", "x"), "nocar"),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "x", "--set", "mass=-3kg"),
            "mass",
        ),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "x", "--set", "wings=2"),
            "wings",
        ),
        (("simulate", "--track", "fsg", "--car", "fsae", "--out", "x", "--set", "mass"), "--set"),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "x", "--step-m", "-1"),
            "--step-m",
        ),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "x", "--line", "nofile.csv"),
            "nofile.csv",
        ),
        (("cars", "--show", "nocar"), "nocar"),
    ],
)
def test_bad_input_gives_one_line_and_nonzero_exit(args, needle, monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_inprocess(monkeypatch, capsys, *args)
    assert code != 0
    assert needle in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_bad_input_in_a_subprocess_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,5,5\n10,0,5,abc\n20,5,5,5\n")
    res = run("simulate", "--track", str(bad), "--car", "fsae", "--out", str(tmp_path / "o"))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert "bad.csv" in res.stderr


def test_simulate_and_optimize_write_the_corners_and_drivability_tables(
    monkeypatch, capsys, tmp_path
):
    """corners.csv beside lap.csv: one row per corner of the lap, in driving order, with the
    columns of lapsim.simulate.corners."""
    from lapsim.simulate.corners import corner_columns, find_corners

    track, car = load_track("fsg"), load_vehicle("fsae")
    expected = find_corners(simulate_lap(track, car))
    for args in (
        ("simulate", "--track", "fsg", "--car", "fsae", "--out", str(tmp_path / "s")),
        (
            "optimize",
            "--track",
            "fsg",
            "--car",
            "fsae",
            "--method",
            "centerline",
            "--out",
            str(tmp_path / "o"),
        ),
    ):
        code, _, err = run_inprocess(monkeypatch, capsys, *args, "--no-plots")
        assert code == 0, err
        table = pd.read_csv(tmp_path / args[-1] / "corners.csv")
        assert list(table.columns) == list(corner_columns([]))
        assert table["corner"].tolist() == [c.number for c in expected]
        assert table["min_speed_mps"].tolist() == pytest.approx([c.min_speed for c in expected])
        flags = pd.read_csv(tmp_path / args[-1] / "drivability.csv")
        assert list(flags.columns) == ["kind", "start_m", "end_m", "asked", "limit"]
        summary = json.loads((tmp_path / args[-1] / "summary.json").read_text())
        assert sum(summary["drivability"]["demands"].values()) == len(flags)


def test_simulate_drivable_writes_the_lap_a_human_can_drive(monkeypatch, capsys, tmp_path):
    out = tmp_path / "d"
    args = ("simulate", "--track", "fsg", "--car", "fsae", "--drivable", "--no-plots")
    code, stdout, err = run_inprocess(
        monkeypatch, capsys, *args, "--driver", "brake_apply_rate=6", "--out", str(out)
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    perfect = simulate_lap(load_track("fsg"), load_vehicle("fsae"))
    drivable = summary["drivable"]
    assert drivable["perfect_lap_time_s"] == pytest.approx(perfect.lap_time)
    assert drivable["lap_time_s"] == pytest.approx(summary["lap_time_s"])
    assert drivable["cost_s"] == pytest.approx(summary["lap_time_s"] - perfect.lap_time)
    assert drivable["cost_s"] > 0
    assert summary["drivability"]["limits"]["brake_apply_rate"] == 6.0
    assert sum(summary["drivability"]["demands"].values()) == 0
    lap = pd.read_csv(out / "lap.csv")
    assert lap["time_s"].iloc[-1] < summary["lap_time_s"]
    assert "drivable lap: +" in stdout and "0 place(s) still beyond the limits" in stdout


def test_simulate_on_the_optimal_gears_says_so(monkeypatch, capsys, tmp_path):
    out = tmp_path / "g"
    args = ("simulate", "--track", "acceleration", "--car", "fsae", "--step-m", "2", "--no-plots")
    code, stdout, err = run_inprocess(
        monkeypatch, capsys, *args, "--gears", "optimal", "-o", str(out)
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    trk = load_track("acceleration", step=2.0)
    lap = simulate_lap(trk, load_vehicle("fsae"), gears="optimal")
    assert summary["gears"] == "optimal"
    assert summary["lap_time_s"] == pytest.approx(lap.lap_time, rel=0.0, abs=1e-12)
    assert "(optimal gears)" in stdout
    assert pd.read_csv(out / "lap.csv")["gear"].tolist() == lap.gear.tolist()


def test_mintime_on_the_optimal_gears_drives_them_in_its_rounds(monkeypatch, capsys, tmp_path):
    # the optimal control's rounds drive the least-time schedule (not the driver model's,
    # with the line's lap driven on the optimal gears only afterwards): one lap time, on the
    # optimal gears of the line returned
    from lapsim.simulate.gears import least_time_schedule

    out = tmp_path / "m"
    args = ("optimize", "--track", "acceleration", "--car", "fsae", "--method", "mintime")
    code, stdout, err = run_inprocess(
        monkeypatch,
        capsys,
        *args,
        "--step-m",
        "2",
        "--gears",
        "optimal",
        "--no-plots",
        "-o",
        str(out),
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["gears"] == "optimal" and summary["status"] == "converged"
    assert summary["shifts"] == summary["gear_changes"] > 0
    assert "(optimal gears)" in stdout
    car = load_vehicle("fsae")
    path = load_track("acceleration", step=2.0).line(pd.read_csv(out / "line.csv")["lambda"])
    gears = least_time_schedule(path, car).gears
    assert pd.read_csv(out / "lap.csv")["gear"].tolist() == gears.tolist()
    lap = simulate_lap(path, car, gears="optimal")
    assert summary["lap_time_s"] == pytest.approx(lap.lap_time, rel=0.0, abs=1e-9)
