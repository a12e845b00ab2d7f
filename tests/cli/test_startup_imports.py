"""What each command imports: the quick commands stay quick because they import little.

Each command runs in a fresh interpreter, as the ``lapsim`` script would, and reports the
top-level packages in ``sys.modules`` when it ends. No wall-clock figures here: the times are
measured in ``benchmarks/bench_startup.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys

#: Runs the command line on argv, then prints the imported top-level packages as JSON.
PROBE = """
import json, sys
sys.argv = ["lapsim", *json.loads(sys.argv[1])]
from lapsim.cli import script
try:
    script()
except SystemExit as exc:
    code = exc.code
print("\\nMODULES " + json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
sys.exit(code)
"""


def imported(*args: str) -> set[str]:
    res = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(list(args))],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    return set(json.loads(res.stdout.rsplit("MODULES ", 1)[1]))


def test_version_imports_no_numerical_package():
    modules = imported("--version")
    heavy = {"numpy", "pandas", "scipy", "numba", "casadi", "matplotlib", "plotly", "pydantic"}
    assert modules & heavy == set()


def test_simulate_without_plots_imports_no_plotting_and_no_casadi(tmp_path):
    modules = imported(
        "simulate", "--track", "oval", "--car", "fsae", "--out", str(tmp_path / "run"), "--no-plots"
    )
    assert (tmp_path / "run" / "lap.csv").is_file()
    assert modules & {"casadi", "matplotlib", "plotly"} == set()


def test_mincurv_without_plots_imports_no_plotting_and_no_casadi(tmp_path):
    modules = imported(
        "optimize",
        "--track",
        "oval",
        "--car",
        "fsae",
        "--method",
        "mincurv",
        "--option",
        "iterations=1",
        "--out",
        str(tmp_path / "run"),
        "--no-plots",
    )
    assert (tmp_path / "run" / "line.csv").is_file()
    assert modules & {"casadi", "matplotlib", "plotly"} == set()


def test_simulate_with_plots_draws_in_a_worker_and_imports_no_casadi(tmp_path):
    """The figures are drawn by a worker process (lapsim.cli.figures): the command itself
    imports neither matplotlib nor casadi, and the figures are in the run when it ends."""
    modules = imported(
        "simulate", "--track", "oval", "--car", "fsae", "--out", str(tmp_path / "run")
    )
    assert (tmp_path / "run" / "track_speed.png").is_file()
    assert (tmp_path / "run" / "speed.png").is_file()
    assert modules & {"casadi", "matplotlib"} == set()
