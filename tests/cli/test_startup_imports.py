"""What each command imports: the quick commands stay quick because they import little.

Each command runs in a fresh interpreter, as the ``lapsim`` script would, and reports the
top-level packages in ``sys.modules`` when it ends. No wall-clock figures here: the times are
measured in ``benchmarks/bench_startup.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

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


def run_probe(*args: str, cwd=None, env=None) -> tuple[int, set[str], str]:
    """Exit code, imported top-level packages and stderr of ``lapsim *args`` in a fresh
    interpreter."""
    res = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(list(args))],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
        env=env,
    )
    assert "MODULES " in res.stdout, res.stderr
    return res.returncode, set(json.loads(res.stdout.rsplit("MODULES ", 1)[1])), res.stderr


def imported(*args: str) -> set[str]:
    code, modules, err = run_probe(*args)
    assert code == 0, err
    return modules


#: What a command that runs no kernel never imports.
KERNEL_PACKAGES = {"numba", "llvmlite", "scipy", "matplotlib", "casadi"}
#: What ``--help`` and the kept listings need none of either (typer's check of the options
#: goes without pydantic: lapsim.cli.coercion).
NUMERICAL_PACKAGES = KERNEL_PACKAGES | {"numpy", "pandas", "pydantic", "pint"}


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


def _help_commands() -> list[tuple[str, ...]]:
    from lapsim.cli.app import COMMANDS, GROUPS

    commands = [(group, name) if group else (name,) for group, name, _ in COMMANDS]
    return [(), *commands, *((group,) for group in GROUPS)]


@pytest.mark.parametrize("command", _help_commands(), ids=lambda c: " ".join(c) or "lapsim")
def test_help_of_every_command_imports_no_kernel_package(command):
    code, modules, err = run_probe(*command, "--help")
    assert code == 0, err
    assert modules & NUMERICAL_PACKAGES == set()


@pytest.mark.parametrize("args", [("tracks",), ("cars",), ("cars", "--show", "fsae")], ids=" ".join)
def test_listings_import_no_kernel_package(tmp_path, args):
    """Once computed (the first listing after an install or a change, or ``lapsim warmup``),
    the listings are read from lapsim's cache folder: no track is built, no car validated."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    first = run_probe(*args, env=env)
    code, modules, err = run_probe(*args, env=env)
    assert code == first[0] == 0, err
    assert modules & NUMERICAL_PACKAGES == set()


#: Usage errors and bad inputs, each with a bit of its one-line message; run in a folder
#: holding a line file without points and a car file with a bad mass.
USAGE_ERRORS = [
    (("simulate", "--track", "Monzza", "--car", "fsae", "--out", "o"), "unknown track 'Monzza'"),
    (("simulate", "--track", "Monza", "--car", "fsea", "--out", "o"), "unknown vehicle 'fsea'"),
    (("simulate", "--track", "no.csv", "--car", "fsae", "--out", "o"), "track file not found"),
    (("simulate", "--track", "Monza", "--car", "fsae", "--out", "o", "--step-m", "abc"), "abc"),
    (("simulate", "--track", "Monza", "--car", "fsae", "--out", "o", "--line", "no.csv"), "no.csv"),
    (
        ("simulate", "--track", "Monza", "--car", "fsae", "--out", "o", "--line", "line.csv"),
        "points",
    ),
    (("simulate", "--track", "Monza", "--car", "car.toml", "--out", "o"), "mass must be"),
    (("simulate", "--track", "Monza", "--car", "fsae", "--out", "o", "--set", "bogus=1"), "bogus"),
    (("optimize", "--track", "Monza", "--car", "fsae", "--out", "o", "--method", "x"), "'x'"),
    (("optimize", "--track", "Monza", "--car", "car.toml", "--out", "o"), "mass must be"),
    (("sensitivity", "--track", "Monza", "--car", "fsae", "--out", "o", "-p", "x"), "PATH=STEP"),
    (("sweep", "--track", "Monza", "--car", "fsae", "--out", "o", "-p", "mass=1"), "START:STOP"),
    (
        ("sweep", "-t", "Monza", "-c", "fsae", "-o", "o", "-p", "mass=1", "--workers", "x"),
        "integer",
    ),
    (("setup", "shifts", "-t", "Monza", "-c", "fsae", "-o", "o", "--method", "x"), "'x'"),
    (("setup", "gearing", "-t", "Monza", "-c", "fsae", "-o", "o", "--bounds", "2"), "--bounds"),
    (("setup", "springs", "-t", "Monza", "-c", "fsae", "-o", "o", "--grid", "1"), "--grid 1"),
    (("setup", "tire-pressure", "-t", "oval", "-c", "x", "-o", "o"), "unknown vehicle 'x'"),
    (("fit-tire", "no.csv", "--out", "tire.toml"), "no.csv"),
    (("simulate", "--track", "Monza"), "Missing option"),
    (("bogus",), "No such command"),
]


@pytest.mark.parametrize(
    ("args", "needle"), USAGE_ERRORS, ids=[" ".join(a) for a, _ in USAGE_ERRORS]
)
def test_a_usage_error_imports_no_kernel_package(tmp_path, args, needle):
    (tmp_path / "line.csv").write_text("x_m,y_m\n")
    (tmp_path / "car.toml").write_text('name = "x"\nmass = "-3 kg"\n')
    code, modules, err = run_probe(*args, cwd=tmp_path)
    assert code == 2 and err.startswith("error: ") and needle in err, err
    assert modules & KERNEL_PACKAGES == set()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["car.toml", "line.csv"]
