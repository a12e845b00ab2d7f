"""The options of the commands that run on the study engine (:mod:`lapsim.studies.engine`):
``--workers N`` local threads, or ``--scheduler ADDRESS`` for a Dask cluster."""

from __future__ import annotations

from typing import Annotated

import typer

from lapsim.errors import LapsimError

#: Most local threads.
MAX_WORKERS = 256

WorkersOption = Annotated[
    int | None,
    typer.Option("--workers", metavar="N", help="Laps run at once (default: the cores)."),
]
SchedulerOption = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        metavar="ADDRESS",
        help="Run on the Dask cluster of this scheduler (tcp://host:8786; the scheduler and "
        "its workers need lapsim installed) instead of on local threads.",
    ),
]


def check_engine_options(workers: int | None, scheduler: str | None) -> None:
    """``--workers`` and ``--scheduler``: one or the other, each within its range."""
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise LapsimError(f"--workers {workers}: expected 1 to {MAX_WORKERS}")
    if scheduler is not None:
        if not scheduler.strip():
            raise LapsimError("--scheduler is empty: give the address of a Dask scheduler")
        if workers is not None:
            raise LapsimError(
                f"--workers {workers} with --scheduler {scheduler}: the cluster's workers run "
                "the laps; give one or the other"
            )


__all__ = ["SchedulerOption", "WorkersOption", "check_engine_options"]
