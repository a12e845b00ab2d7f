"""The typed method options (lapsim.optimize.options), the status enum and the diagnostics
records with the summary keys ``summary.json`` carries."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from lapsim.errors import LapsimError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line
from lapsim.optimize.diagnostics import (
    GatesDiagnostics,
    LocalMinimum,
    MintimeDiagnostics,
    StartStop,
    StopReason,
)
from lapsim.optimize.methods import OPTIONS, build_options
from lapsim.optimize.options import (
    OPTION_CLASSES,
    CenterlineOptions,
    GatesOptions,
    MincurvOptions,
    MintimeOptions,
)
from lapsim.optimize.result import SUCCESSFUL, LineStatus


@pytest.mark.parametrize("cls", list(OPTION_CLASSES.values()), ids=list(OPTION_CLASSES))
def test_options_are_frozen_and_their_fields_are_the_command_line_keys(cls):
    options = cls()
    assert OPTIONS[cls.method] == cls.names()
    for key in cls.names():
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(options, key, getattr(options, key))
    assert cls.build() == options


def test_values_are_checked_and_normalized_once():
    options = GatesOptions(
        starts="centre, outside,centre", max_iter=np.int64(5), tol=1, gate_step=np.float64(4.0)
    )
    assert options.starts == ("centre", "outside")
    assert type(options.max_iter) is int and type(options.tol) is float
    assert type(options.gate_step) is float
    assert hash(options) == hash(
        GatesOptions(starts=("centre", "outside"), max_iter=5, tol=1.0, gate_step=4.0)
    )
    for bad, needle in [
        ({"max_iter": -1}, "gates option max_iter must be an integer >= 0, got -1"),
        ({"max_iter": 2.0}, "max_iter must be an integer"),
        ({"tol": "1e-7"}, "gates option tol must be a number, got '1e-7'"),
        ({"max_time": float("nan")}, "max_time must be > 0 s, got nan"),
        ({"smoothing": -1.0}, "smoothing must be >= 0 m, got -1.0"),
        ({"starts": ()}, "starts must name some of centre, inside"),
        ({"direction": "newton"}, "direction must be one of lbfgs, gradient"),
    ]:
        with pytest.raises(LapsimError, match=needle):
            GatesOptions(**bad)
    with pytest.raises(LapsimError, match="mincurv option iterations must be an integer >= 1"):
        MincurvOptions(iterations=0)
    with pytest.raises(LapsimError, match="mintime option verbose must be True or False, got 1"):
        MintimeOptions(verbose=1)
    with pytest.raises(
        LapsimError,
        match="mintime option warm_start must be one of mincurv, centerline, got 'gates'",
    ):
        MintimeOptions(warm_start="gates")


def test_unknown_keys_list_the_valid_ones():
    with pytest.raises(
        LapsimError,
        match=r"^option 'iter' is not an option of method 'mincurv'; "
        r"it takes iterations, tol, step, solver$",
    ):
        MincurvOptions.build(keywords={"iter": 3})
    with pytest.raises(
        LapsimError,
        match=r"^--option 'solver' is not an option of method "
        r"'mincurv'; it takes iterations, tol, step$",
    ):
        build_options("mincurv", {"solver": None}, where="--option")
    with pytest.raises(
        LapsimError, match="'tol' is not an option of method 'centerline'; it takes no options"
    ):
        build_options("centerline", {"tol": 1.0}, where="--option")


def test_keywords_go_on_top_of_an_options_object():
    base = GatesOptions(starts="centre", max_iter=50)
    assert GatesOptions.build(base) is base
    assert GatesOptions.build(base, {"max_iter": 5}) == GatesOptions(starts="centre", max_iter=5)
    with pytest.raises(
        LapsimError, match="gates: options must be a GatesOptions, got MincurvOptions"
    ):
        GatesOptions.build(MincurvOptions())


def test_optimize_line_takes_an_options_object():
    track, car = load_track("fsg"), load_vehicle("fsae")
    by_object = optimize_line(track, car, "mincurv", options=MincurvOptions(iterations=1))
    by_keyword = optimize_line(track, car, "mincurv", iterations=1)
    assert by_object.iterations == by_keyword.iterations == 1
    assert np.array_equal(by_object.lam, by_keyword.lam)
    assert optimize_line(track, car, "centerline", options=CenterlineOptions()).success
    with pytest.raises(LapsimError, match="mincurv: options must be a MincurvOptions"):
        optimize_line(track, car, "mincurv", options=GatesOptions())


def test_the_options_import_nothing_heavy():
    code = (
        "import sys, lapsim.optimize.methods; "
        "print(sorted({'numpy', 'scipy', 'numba', 'casadi', 'pandas'} & set(sys.modules)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_status_is_an_enum_equal_to_its_text():
    assert LineStatus.CONVERGED == "converged" and f"{LineStatus.STALLED}" == "stalled"
    assert json.dumps({"status": LineStatus.NOT_IMPROVED}) == '{"status": "not_improved"}'
    assert set(SUCCESSFUL) == {LineStatus.CONVERGED, LineStatus.STALLED}
    assert [s.value for s in LineStatus] == [
        "converged",
        "max_iterations",
        "interrupted",
        "solver_failed",
        "not_improved",
        "stalled",
    ]


def test_diagnostics_summaries_keep_the_summary_json_keys():
    stop = StartStop(
        status=LineStatus.STALLED,
        message="stalled: ...",
        reason=StopReason.SWITCH,
        promised_gain=2e-3,
        trial_step=1e-4,
        actual_change=1e-3,
        switch_places=1,
        switch_distance=120.0,
        switch_change=1e-3,
    )
    minimum = LocalMinimum(
        start="centre",
        lap_time=19.5,
        start_lap_time=23.6,
        start_line_lap_time=23.7,
        iterations=40,
        solve_time=3.0,
        model_lap_time=19.4,
        stop=stop,
        distinct=True,
        same_as=None,
        max_offset_to_best=0.0,
        lam_fingerprint="abc",
    )
    gates = GatesDiagnostics(
        local_minima=(minimum,),
        start="centre",
        gate_step=2.0,
        design_gates=154,
        model_lap_time=19.4,
        returned_iteration=40,
        total_iterations=40,
        lap_evaluations=100,
        gradient_evaluations=41,
        workers=np.int64(1),
    )
    summary = gates.summary()
    assert list(summary) == [
        "local_minima",
        "start",
        "gate_step_m",
        "design_gates",
        "model_lap_time_s",
        "returned_iteration",
        "total_iterations",
        "lap_evaluations",
        "gradient_evaluations",
        "workers",
    ]
    assert summary["local_minima"] == [
        {
            "start": "centre",
            "lap_time_s": 19.5,
            "start_lap_time_s": 23.6,
            "start_line_lap_time_s": 23.7,
            "iterations": 40,
            "solve_time_s": 3.0,
            "model_lap_time_s": 19.4,
            "status": "stalled",
            "message": "stalled: ...",
            "distinct": True,
            "same_as": None,
            "max_offset_to_best_m": 0.0,
            "lam_fingerprint": "abc",
        }
    ]
    assert type(summary["workers"]) is int and type(summary["local_minima"][0]["status"]) is str
    assert GatesDiagnostics(local_minima=()).summary() == {"local_minima": []}
    assert MintimeDiagnostics(
        model="point_mass", warm_start="mincurv", time_warm_start=0.5
    ).summary() == {"model": "point_mass", "warm_start": "mincurv", "time_warm_start_s": 0.5}
    json.dumps(summary)
