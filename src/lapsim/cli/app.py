"""The ``lapsim`` command line: the root options, the ``setup`` group, and every command,
registered here and nowhere else (:data:`COMMANDS`).

The command modules define plain functions and import nothing of this module, so the imports
point one way: :mod:`lapsim.cli.entry` -> this module -> the command modules ->
:mod:`lapsim.cli.options`. A new command is one function in a command module and one row of
:data:`COMMANDS`; ``--help`` lists the commands in that order, then the groups.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any

import typer

from lapsim import __version__
from lapsim.cli import commands, spring_commands, study_commands, sweep_commands, tire_commands

app = typer.Typer(
    add_completion=False,
    no_args_is_help=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is plain: "[m]" is a unit, not markup
    context_settings={"help_option_names": ["--help", "-h"]},
    help="Lap-time simulation on real circuits and Formula Student courses.",
)
setup_app = typer.Typer(
    no_args_is_help=True,
    help="Setup studies: the car's setup found for lap time on a track.",
)

#: Every command: the group it belongs to ("" the root, "setup"), its name, its function.
COMMANDS: tuple[tuple[str, str, Callable[..., Any]], ...] = (
    ("", "simulate", commands.simulate),
    ("", "optimize", commands.optimize),
    ("", "tracks", commands.tracks),
    ("", "cars", commands.cars),
    ("", "warmup", commands.warmup),
    ("", "sensitivity", study_commands.sensitivity),
    ("", "sweep", sweep_commands.sweep),
    ("", "fit-tire", tire_commands.fit_tire),
    ("setup", "shifts", study_commands.setup_shifts),
    ("setup", "gearing", study_commands.setup_gearing),
    ("setup", "springs", spring_commands.setup_springs),
    ("setup", "tire-pressure", tire_commands.setup_tire_pressure),
)
#: The groups of commands, by name.
GROUPS = {"": app, "setup": setup_app}


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lapsim {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="On an internal error, show the traceback.")
    ] = False,
) -> None:
    """lapsim: the fastest speed, gear and pedal inputs at every metre of a circuit."""


for _group, _name, _function in COMMANDS:
    GROUPS[_group].command(_name)(_function)
app.add_typer(setup_app, name="setup")

__all__ = ["COMMANDS", "app", "setup_app"]
