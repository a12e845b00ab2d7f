"""Usage errors and unexpected errors: one line, the right exit code, never a traceback."""

from __future__ import annotations

import dataclasses
import inspect
import subprocess
import sys
from importlib import import_module

import pytest

from lapsim.optimize.methods import API_KEYWORDS, METHODS, OPTIONS
from lapsim.optimize.options import OPTION_CLASSES
from tests.cli.test_cli import run_inprocess


def run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lapsim", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ((), "missing command"),
        (("simulate",), "Missing option '--track'"),
        (("simulate", "--track", "fsg", "--car", "fsae"), "Missing option '--out'"),
        (("bogus",), "No such command 'bogus'"),
        (("simulate", "--trak", "fsg"), "No such option: --trak"),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "o", "--step-m", "abc"),
            "--step-m must be a number > 0 in m, got 'abc'",
        ),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "o", "--step-m", "1_000"),
            "got '1_000'",
        ),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "o", "--sectors", "100000"),
            "--sectors must be a whole number from 1 to 100",
        ),
        (
            ("optimize", "--track", "fsg", "--car", "fsae", "--out", "o", "--margin-m", "nan"),
            "--margin-m must be a number >= 0 in m, got 'nan'",
        ),
        (
            (
                "optimize",
                "--track",
                "fsg",
                "--car",
                "fsae",
                "--out",
                "o",
                "--method",
                "gates",
                "--option",
                "bogus=1",
            ),
            "'bogus' is not an option of method 'gates'; it takes gate_step, starts, max_iter",
        ),
        (
            (
                "optimize",
                "--track",
                "fsg",
                "--car",
                "fsae",
                "--out",
                "o",
                "--method",
                "shortest",
                "--option",
                "tol=1",
            ),
            "it takes no options",
        ),
        (
            (
                "optimize",
                "--track",
                "fsg",
                "--car",
                "fsae",
                "--out",
                "o",
                "--method",
                "mincurv",
                "--option",
                "solver=x",
            ),  # a Python-only keyword (API_KEYWORDS) is no --option
            "'solver' is not an option of method 'mincurv'; it takes iterations, tol, step",
        ),
        (("optimize", "--track", "fsg", "--car", "fsae", "--out", ""), "--out is empty"),
        (("cars", "--set", "mass=3kg"), "--set applies to the car given with --show"),
        (
            ("simulate", "--track", "fsg", "--car", "fsae", "--out", "o", "--gears", "fastest"),
            "--gears 'fastest': expected one of driver, optimal",
        ),
        (
            ("sensitivity", "--track", "fsg", "--car", "fsae", "--out", "o", "--line", "mincruv"),
            "--line 'mincruv': no such file, and not a method; expected a line file or one of ",
        ),
        (
            ("setup", "tire-pressure", "-t", "fsg", "-c", "fsae", "-o", "o", "--line", "x.csv"),
            "--line 'x.csv': no such file, and not a method",
        ),
        (
            ("optimize", "--track", "fsg", "--car", "fsae", "--out", "o", "--method", "mintime")
            + ("--gears", "optimal", "--option", "gears=driver"),
            "--option gears=driver contradicts --gears optimal: give one",
        ),
    ],
)
def test_a_usage_error_is_one_line_and_exit_2(tmp_path, args, needle):
    res = run(*args, cwd=tmp_path)
    assert res.returncode == 2, res
    assert res.stderr.startswith("error: ") and len(res.stderr.splitlines()) == 1, res.stderr
    assert needle in res.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written, not even an output folder


def test_help_is_exit_0_and_shows_units_defaults_and_method_options():
    res = run("optimize", "--help")
    assert res.returncode == 0 and not res.stderr
    text = " ".join(res.stdout.split())
    assert "[m]" in text and "default 0.25 m" in text and "[default: mincurv]" in text
    for method, keys in OPTIONS.items():
        assert f"{method}: {', '.join(keys) if keys else '(none)'}" in text
    assert "[default: 3]" in " ".join(run("simulate", "--help").stdout.split())


def test_the_option_table_matches_every_methods_signature():
    """Every method takes its options object (whose fields are the command-line options,
    OPTIONS), then the keywords only the Python API takes (API_KEYWORDS: solver settings
    objects), and the options as keywords."""
    assert set(API_KEYWORDS) == set(OPTIONS) == set(METHODS) == set(OPTION_CLASSES)
    for method, (module, name) in METHODS.items():
        cls = OPTION_CLASSES[method]
        assert OPTIONS[method] == tuple(f.name for f in dataclasses.fields(cls)), method
        params = inspect.signature(getattr(import_module(module), name)).parameters
        keys = [
            p
            for p, v in params.items()
            if v.kind is inspect.Parameter.KEYWORD_ONLY and p not in ("margin", "progress")
        ]
        assert tuple(keys) == ("options", *API_KEYWORDS[method]), method
        assert params["options"].annotation == f"{cls.__name__} | None", method
        assert list(params.values())[-1].kind is inspect.Parameter.VAR_KEYWORD, method


def test_an_unexpected_error_is_one_line_exit_1_with_a_debug_hint(tmp_path, monkeypatch, capsys):
    from lapsim.simulate import lap

    def broken(*args, **kwargs):
        raise ZeroDivisionError("deep inside")

    monkeypatch.setattr(lap, "simulate_lap", broken)
    args = ("simulate", "--track", "fsg", "--car", "fsae", "--out", str(tmp_path / "o"))
    code, _, err = run_inprocess(monkeypatch, capsys, *args)
    assert code == 1
    assert err.strip() == (
        "error: internal error (ZeroDivisionError: deep inside); rerun with "
        "--debug to see the traceback, and please report it"
    )
    assert not (tmp_path / "o").exists()
    with pytest.raises(ZeroDivisionError):
        run_inprocess(monkeypatch, capsys, "--debug", *args)


def test_control_characters_never_reach_the_terminal(tmp_path):
    res = run(
        "simulate",
        "--track",
        "no\x1b[31mtrack\nsecond line",
        "--car",
        "fsae",
        "--out",
        str(tmp_path / "o"),
    )
    assert res.returncode == 2
    assert "\x1b" not in res.stderr and len(res.stderr.splitlines()) == 1


def test_every_command_is_registered_once_in_the_app():
    """Commands are registered in lapsim.cli.app and nowhere else: every public function of the
    command modules is one row of COMMANDS, and the command line has exactly those commands;
    a command line that names one builds that one only."""
    from typer.main import get_command

    from lapsim.cli import app

    modules = ("commands", "study_commands", "sweep_commands", "tire_commands", "spring_commands")
    public = {
        getattr(module, name)
        for module in (import_module(f"lapsim.cli.{m}") for m in modules)
        for name in module.__all__
    }
    functions = [app.function(target) for _, _, target in app.COMMANDS]
    assert len(functions) == len(set(functions)) and set(functions) == public
    root = get_command(app.build())
    names = {("", n) for n in root.commands if n not in app.GROUPS}
    names |= {(g, n) for g in app.GROUPS for n in root.commands[g].commands}
    assert names == {(group, name) for group, name, _ in app.COMMANDS}
    one = get_command(app.build(["--debug", "setup", "springs", "-t", "fsg"]))
    assert list(one.commands) == ["setup"] and list(one.commands["setup"].commands) == ["springs"]
    assert list(get_command(app.build(["tracks"])).commands) == ["tracks"]
    assert set(get_command(app.build(["bogus"])).commands) == set(root.commands)


#: The lapsim script with an exit function, an object the interpreter's teardown would free
#: (saying so) and, with ``thread``, a thread still working.
EXITING = """
import atexit, sys, threading, time
atexit.register(lambda: print("exit function ran", flush=True))
class Freed:
    def __del__(self):
        print("freed at teardown", flush=True)
kept = Freed()
if sys.argv[1] == "thread":
    threading.Thread(target=lambda: (time.sleep(0.5), print("thread done", flush=True))).start()
sys.argv = ["lapsim", "--version"]
from lapsim.cli import script
script()
"""


@pytest.mark.parametrize("thread", ["none", "thread"])
def test_the_script_ends_as_the_interpreter_would(thread):
    """The lapsim script skips the interpreter's teardown (lapsim.cli.entry.exit_now), but its
    output, its exit functions and the threads still running end as they always did (with a
    thread still running, the interpreter exits as usual, teardown included)."""
    res = subprocess.run(
        [sys.executable, "-c", EXITING, thread], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].startswith("lapsim ") and "exit function ran" in lines
    assert ("thread done" in lines) == ("freed at teardown" in lines) == (thread == "thread")
