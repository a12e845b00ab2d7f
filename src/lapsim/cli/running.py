"""What every command that does work shares: how it stops, what it records of its command
line, and the compile-on-first-use step before a kernel runs."""

from __future__ import annotations

import sys

import typer

from lapsim import interrupt


class Interrupted(Exception):
    """Ctrl-C or SIGTERM ended the command; the message says what was saved (exit 130)."""


def argv() -> list[str]:
    """The command line, as recorded in a run folder."""
    return list(sys.argv[1:])


def stopped_before(what: str, out: str) -> Interrupted:
    """The stop that came before ``what``: nothing was written into ``out``."""
    return Interrupted(
        f"interrupted ({interrupt.reason()}) before {what}: nothing written, {out} is as it was"
    )


def compiled_first(out: str) -> None:
    """Compile every method's kernels first if nothing has (a plain ``pip install``), saying
    so on stderr; see :mod:`lapsim.warmup`."""
    from lapsim.warmup import ensure_warm

    report = ensure_warm(notify=lambda text: typer.echo(text, err=True))
    if report is not None and report.interrupted:
        raise stopped_before("the kernels were compiled", out)
