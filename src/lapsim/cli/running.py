"""What every command that does work shares: its checks before any work, how it stops, what
it records of its command line, and what it says when its first run compiles."""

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


#: Said on stderr when a command's first run compiles its kernels.
COMPILING = (
    "compiling the kernels this command runs (once, on the first run after an install or an "
    "upgrade; 'lapsim warmup' compiles every method's at once)..."
)


def say_when_compiling() -> None:
    """Say :data:`COMPILING` on a terminal's stderr if numba compiles during this command (a
    first run), when it starts to; nothing is said when the kernels load from numba's cache,
    nor into a pipe or a file (a script's or a test's stderr stays the command's own)."""
    from lapsim._jit import on_first_compile

    if sys.stderr.isatty():
        on_first_compile(lambda: typer.echo(COMPILING, err=True))


def check_run(out: str, track: str, car: str) -> None:
    """What a command checks before any work, after its options: an unknown ``--track`` or
    ``--car`` name or a missing file (nothing is parsed yet, so this is quick), and the
    ``--out`` folder (:func:`lapsim.io.run_folder.check_target`)."""
    from lapsim.io.run_folder import check_target
    from lapsim.io.track_catalog import check_track
    from lapsim.io.vehicle_files import check_vehicle

    check_track(track)
    check_vehicle(car)
    check_target(out)
