"""`lapsim optimize`: files written, the comparison table, bad input."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from tests.cli.test_cli import run_inprocess


def test_optimize_writes_line_lap_summary_and_plots(tmp_path, monkeypatch, capsys):
    out = tmp_path / "opt"
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "optimize",
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--method",
        "centerline",
        "--out",
        str(out),
    )
    assert code == 0, err
    line = pd.read_csv(out / "line.csv")
    assert list(line.columns) == ["distance_m", "x_m", "y_m", "lambda"]
    assert line["lambda"].between(0, 1).all()
    summary = json.loads((out / "summary.json").read_text())
    for key in ("lap_time_s", "method", "success", "status", "iterations", "solve_time_s"):
        assert key in summary
    assert summary["method"] == "centerline" and summary["success"] is True
    for name in ("track_line.png", "convergence.png", "speed.png", "lap.csv"):
        assert (out / name).stat().st_size > 1000
    # the saved line re-simulates to the same lap
    again = tmp_path / "again"
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "simulate",
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--line",
        str(out / "line.csv"),
        "--out",
        str(again),
        "--no-plots",
    )
    assert code == 0, err
    t = json.loads((again / "summary.json").read_text())["lap_time_s"]
    assert t == pytest.approx(summary["lap_time_s"], rel=1e-9)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (("--method", "fastest"), "fastest"),
        (("--method", "centerline", "--option", "nokey"), "--option"),
        (("--method", "centerline", "--option", "iterations=3"), "iterations"),
        (("--method", "centerline", "--margin-m", "-1"), "--margin-m"),
        (("--method", "centerline", "--margin-m", "3"), "narrower"),
    ],
)
def test_optimize_bad_input(extra, needle, tmp_path, monkeypatch, capsys):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "optimize",
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--out",
        str(tmp_path / "o"),
        "--no-plots",
        *extra,
    )
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow  # about 55 s: every method, mintime included, on fsg
def test_optimize_all_methods_writes_a_comparison(tmp_path, monkeypatch, capsys):
    out = tmp_path / "all"
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "optimize",
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--method",
        "all",
        "--out",
        str(out),
        "--no-plots",
    )
    assert code == 0, err
    table = pd.read_csv(out / "comparison.csv")
    assert list(table["method"]) == ["centerline", "shortest", "mincurv", "gates", "mintime"]
    times = dict(zip(table["method"], table["lap_time_s"], strict=True))
    # every optimized line beats the centerline (23.54 s) by a margin: measured 18.57 s to
    # 18.66 s. Which optimizer is fastest is left to tests/regression/test_racing_lines.py:
    # here gates (18.60 s) and mintime (18.57 s) are 0.03 s apart, and gates stops where a gear
    # switch blocks it, which depends on the machine
    for method in ("mincurv", "gates", "mintime"):
        assert times[method] < times["centerline"] - 3.0, method
    gates = json.loads((out / "gates" / "summary.json").read_text())
    assert gates["local_minima"] and all("lap_time_s" in m for m in gates["local_minima"])
    for method in times:
        assert (out / method / "line.csv").is_file()
        summary = json.loads((out / method / "summary.json").read_text())
        assert summary["lap_time_s"] == pytest.approx(times[method], abs=1e-6), method  # %.6f
        assert summary["success"] is True, f"{method}: {summary['message']}"


def test_ctrl_c_saves_the_best_line_stops_the_remaining_methods_and_exits_130(
    tmp_path, monkeypatch, capsys
):
    from lapsim.optimize import api

    real = api.optimize_line

    def interrupted_in_mincurv(track, car, method, progress=None, **options):
        if method != "mincurv":
            return real(track, car, method, progress=progress, **options)

        def ctrl_c(info):
            raise KeyboardInterrupt

        return real(track, car, method, progress=ctrl_c, **options)

    monkeypatch.setattr(api, "optimize_line", interrupted_in_mincurv)
    out = tmp_path / "all"
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        "optimize",
        "--track",
        "fsg",
        "--car",
        "fsae",
        "--method",
        "all",
        "--out",
        str(out),
        "--no-plots",
    )
    assert code == 130
    assert "interrupted" in err and "Traceback" not in err
    summary = json.loads((out / "mincurv" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["success"] is False
    assert pd.read_csv(out / "mincurv" / "line.csv")["lambda"].between(0, 1).all()
    table = pd.read_csv(out / "comparison.csv")
    assert list(table["method"]) == ["centerline", "shortest", "mincurv"]
    assert not (out / "gates").exists() and not (out / "mintime").exists()
