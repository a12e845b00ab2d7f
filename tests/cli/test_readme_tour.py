"""The README's command-line tour runs as written, in a fresh folder (slow: it optimizes)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def tour_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    tour = text[text.index("## A short tour") : text.index("### Python")]
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", tour, flags=re.S):
        for line in block.splitlines():
            command = line.split("  #")[0].strip()
            if command:
                commands.append(command)
    return commands


def test_the_first_screen_has_two_set_up_commands_and_says_what_demo_writes():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    first = re.search(r"```bash\n(.*?)```", text, flags=re.S)
    assert first is not None
    commands = [line.split("#")[0].strip() for line in first.group(1).splitlines()]
    assert [c for c in commands if c] == ["make demo", "make test"]
    after = text[first.end() : text.index("## A short tour")]
    for name in ("results/demo/", "results/demo-mincurv/", "centre line", "racing line"):
        assert name in after, name


def test_make_demo_laps_the_centre_line_and_the_mincurv_line():
    """``make demo`` shows the racing line's lap beside the centre line's: both commands,
    each writing the folder the README names."""
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    body = makefile[makefile.index("\ndemo:") :].split("\n\n")[0]
    recipe = [line.strip() for line in body.splitlines()[1:] if line.startswith("\t")]
    assert recipe[0].startswith("$(BIN)/lapsim simulate ") and "--out results/demo" in recipe[0]
    assert "--line" not in recipe[0]  # the centre line, as its headline says
    assert recipe[1].startswith("$(BIN)/lapsim optimize ")
    assert "--method mincurv" in recipe[1] and "--out results/demo-mincurv" in recipe[1]


def test_the_tour_has_the_commands_a_new_user_needs():
    commands = tour_commands()
    assert commands[0] == "source .venv/bin/activate"
    assert any(c.startswith("lapsim simulate") for c in commands)
    assert any(c.startswith("lapsim optimize") for c in commands)


@pytest.mark.slow
def test_every_tour_command_runs_in_a_fresh_folder(tmp_path):
    for command in tour_commands()[1:]:  # the first activates the virtual environment
        argv = shlex.split(command)
        redirect = None
        if ">" in argv:
            redirect, argv = tmp_path / argv[argv.index(">") + 1], argv[: argv.index(">")]
        if argv[0] == "cp":
            argv[1] = str(ROOT / argv[1])
        elif argv[0] == "lapsim":
            argv = [sys.executable, "-m", "lapsim", *argv[1:]]
        res = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert res.returncode == 0, (command, res.stderr)
        if redirect is not None:
            redirect.write_text(res.stdout)
    for folder in ("monza", "fsg", "mine", "mincurv", "all", "again"):
        assert (tmp_path / "runs" / folder / "lapsim-run.json").is_file(), folder
