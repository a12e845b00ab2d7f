"""The ``lapsim`` command line: the root options, the ``setup`` group, and every command,
registered here and nowhere else (:data:`COMMANDS`).

The command modules define plain functions and import nothing of this module, so the imports
point one way: :mod:`lapsim.cli.entry` -> this module -> the command modules ->
:mod:`lapsim.cli.options`. A new command is one function in a command module and one row of
:data:`COMMANDS`; ``--help`` lists the commands in that order, then the groups.

:func:`build` makes the command line for one run: when the command line names a command, only
that command's module is imported and only that command is built (typer builds every
registered command before it parses anything, a tenth of a second for all of them); otherwise
(``--help``, a missing or unknown command) every one, so that the help and the errors list
them all.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from importlib import import_module
from typing import Annotated, Any

import typer

from lapsim import __version__
from lapsim.cli import coercion

#: Every command: its group ("" the root, or "setup"), its name, and its function as
#: ``module:function`` of :mod:`lapsim.cli` (imported only when the command is built).
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("", "simulate", "commands:simulate"),
    ("", "optimize", "commands:optimize"),
    ("", "tracks", "commands:tracks"),
    ("", "cars", "commands:cars"),
    ("", "warmup", "commands:warmup"),
    ("", "sensitivity", "study_commands:sensitivity"),
    ("", "sweep", "sweep_commands:sweep"),
    ("", "fit-tire", "tire_commands:fit_tire"),
    ("setup", "shifts", "study_commands:setup_shifts"),
    ("setup", "gearing", "study_commands:setup_gearing"),
    ("setup", "springs", "spring_commands:setup_springs"),
    ("setup", "tire-pressure", "tire_commands:setup_tire_pressure"),
)
#: The groups: name -> help.
GROUPS = {"setup": "Setup studies: the car's setup found for lap time on a track."}


def function(target: str) -> Callable[..., Any]:
    """The command function of a :data:`COMMANDS` target, ``module:function``."""
    module, _, name = target.partition(":")
    return getattr(import_module(f"lapsim.cli.{module}"), name)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lapsim {__version__}")
        raise typer.Exit()


def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="On an internal error, show the traceback.")
    ] = False,
) -> None:
    """lapsim: the fastest speed, gear and pedal inputs at every metre of a circuit."""


def _named(argv: Sequence[str]) -> tuple[str, str] | None:
    """The (group, name) of :data:`COMMANDS` that ``argv`` runs, ``("", "")`` for
    ``--version`` before any command (no command is needed), or None (no command, an unknown
    one, a group alone). The root options take no values, so the first word that is not an
    option is the command (or its group)."""
    words = [a for a in argv if not a.startswith("-")]
    if "--version" in argv[: argv.index(words[0]) if words else len(argv)]:
        return "", ""
    known = {(group, name) for group, name, _ in COMMANDS}
    if words and ("", words[0]) in known:
        return "", words[0]
    if len(words) > 1 and (words[0], words[1]) in known:
        return words[0], words[1]
    return None


def build(argv: Sequence[str] | None = None) -> typer.Typer:
    """The command line for ``argv`` (default: with every command)."""
    coercion.install()  # text options and flags checked without pydantic
    app = typer.Typer(
        add_completion=False,
        no_args_is_help=False,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,  # help text is plain: "[m]" is a unit, not markup
        context_settings={"help_option_names": ["--help", "-h"]},
        help="Lap-time simulation on real circuits and Formula Student courses.",
    )
    app.callback()(_root)
    groups = {"": app}
    for name, help_text in GROUPS.items():
        groups[name] = typer.Typer(no_args_is_help=True, help=help_text)
    chosen = None if argv is None else _named(argv)
    for group, name, target in COMMANDS:
        if chosen is None or chosen == (group, name):
            groups[group].command(name)(function(target))
    for name in GROUPS:
        if chosen is None or chosen[0] == name:
            app.add_typer(groups[name], name=name)
    return app


__all__ = ["COMMANDS", "GROUPS", "build", "function"]
