"""The options that several commands share, their help texts and the checks of their values.

A command declares a shared option with one line, ``track: TrackOption`` or, where the help
text is the command's own, ``out: Annotated[str, out_option("Folder for ...")]``; the checks
(:func:`read_number`, :func:`read_count`, :func:`check_line_options`,
:func:`check_engine_options`) run before any work, so a bad value is a usage error (exit 2)
and nothing is written.

This module imports only typer and :mod:`lapsim.errors`: every command module imports it, and
``lapsim --help`` must stay quick.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

import typer

from lapsim.errors import LapsimError

TRACK_HELP = "Bundled track name (see 'lapsim tracks') or a track file (CSV, cone map)."
CAR_HELP = "Bundled car name (see 'lapsim cars') or a car TOML file."
SET_HELP = (
    "Override a car field by its dotted path: KEY=VALUE with units, e.g. "
    "engine.rev_limit=7100rpm; repeatable."
)
STEP_HELP = "Resampling step [m]; default 2 m on circuits, 0.5 m on Formula Student courses."
PLOTS_HELP = "Write the PNG plots."
STUDY_OUT_HELP = (
    "Folder for evaluations.csv, lap.csv, line.csv, summary.json, car.toml and the plots."
)
#: The line a study drives when ``--line`` is not given (lapsim.studies.line.DEFAULT_LINE).
STUDY_LINE_DEFAULT = "mincurv"
STUDY_LINE_HELP = (
    "The line every car of the study drives: mincurv (the default: the minimum-curvature "
    "line of the car as it is, optimized once and written to line.csv), centerline (the "
    "track's reference line), shortest, gates or mintime (that method's line of the car as "
    "it is, optimized once), or a FILE (a line.csv of 'lapsim optimize' or x_m,y_m points; "
    "./NAME for a file named like a method)."
)
OPTIMIZE_LINE_HELP = "The same as --line METHOD (kept for scripts written before --line took one)."
REOPTIMIZE_LINE_HELP = (
    "Optimize the line again for every car evaluated (centerline, shortest, mincurv, "
    "gates, mintime) instead of driving one line."
)
WORKERS_HELP = "Laps run at once (default: the cores)."
SCHEDULER_HELP = (
    "Run on the Dask cluster of this scheduler (tcp://host:8786; the scheduler and "
    "its workers need lapsim installed) instead of on local threads."
)
GEARS_HELP = (
    "Gear schedule: driver (the driver model's choice as it drives) or optimal (the least-time "
    "schedule of the exact dynamic programme; with --driver, the driver's shift interval)."
)
STUDY_GEARS_HELP = (
    "Each car's own gear schedule: driver (the driver model's choice as it drives) or optimal "
    "(its least-time schedule of the exact dynamic programme); either way shared with the "
    "cars it is compared with, the fastest counting."
)
#: The values of ``--gears`` (lapsim.simulate.gears.SCHEDULES and lapsim.studies.schedules.
#: GEARS, named here so that checking them imports no kernel).
GEAR_SCHEDULES = ("driver", "optimal")
#: The values of ``setup gearing --gears`` (lapsim.studies.gearing.GEARS): also the quick
#: two-label heuristic schedule, its default.
GEARING_GEARS = ("driver", "heuristic", "optimal")
#: Most local threads of ``--workers``.
MAX_WORKERS = 256


def out_option(help: str) -> Any:
    """``--out``/``-o FOLDER``, with the command's own help (what the folder holds)."""
    return typer.Option("--out", "-o", metavar="FOLDER", help=help)


def step_option(help: str = STEP_HELP) -> Any:
    """``--step-m M``, a text checked by :func:`read_number` (``"1_000"`` is refused)."""
    return typer.Option("--step-m", metavar="M", help=help)


def line_option(help: str = STUDY_LINE_HELP) -> Any:
    """``--line FILE``: the line to drive."""
    return typer.Option("--line", metavar="FILE", help=help)


TrackOption = Annotated[str, typer.Option("--track", "-t", metavar="NAME|FILE", help=TRACK_HELP)]
CarOption = Annotated[str, typer.Option("--car", "-c", metavar="NAME|FILE", help=CAR_HELP)]
SetOption = Annotated[list[str] | None, typer.Option("--set", metavar="KEY=VALUE", help=SET_HELP)]
PlotsOption = Annotated[bool, typer.Option("--plots/--no-plots", help=PLOTS_HELP)]
StepOption = Annotated[str | None, step_option()]
StudyLineOption = Annotated[
    str | None, typer.Option("--line", metavar="METHOD|FILE", help=STUDY_LINE_HELP)
]
OptimizeLineOption = Annotated[
    str | None,
    typer.Option("--optimize-line", metavar="METHOD", help=OPTIMIZE_LINE_HELP, hidden=True),
]
ReoptimizeLineOption = Annotated[
    str | None, typer.Option("--reoptimize-line", metavar="METHOD", help=REOPTIMIZE_LINE_HELP)
]
GearsOption = Annotated[str, typer.Option("--gears", metavar="driver|optimal", help=GEARS_HELP)]
StudyGearsOption = Annotated[
    str, typer.Option("--gears", metavar="driver|optimal", help=STUDY_GEARS_HELP)
]
WorkersOption = Annotated[int | None, typer.Option("--workers", metavar="N", help=WORKERS_HELP)]
SchedulerOption = Annotated[
    str | None, typer.Option("--scheduler", metavar="ADDRESS", help=SCHEDULER_HELP)
]


#: A plain decimal number: digits, an optional point and exponent (no "1_000", no hex).
_NUMBER = r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?"


def read_gears(value: str, known: tuple[str, ...] = GEAR_SCHEDULES) -> str:
    """The ``--gears`` value, one of ``known``, checked before any work."""
    if value not in known:
        raise LapsimError(f"--gears {value!r}: expected one of {', '.join(known)}")
    return value


def read_number(flag: str, text: str | None, unit: str, *, zero: bool = False) -> float | None:
    """A numeric option, finite and > 0 (>= 0 with ``zero``), or None if not given."""
    if text is None:
        return None
    expected = ">= 0" if zero else "> 0"
    if not re.fullmatch(_NUMBER, text.strip()):
        raise LapsimError(f"{flag} must be a number {expected} in {unit}, got {text!r}")
    value = float(text)
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero):
        raise LapsimError(f"{flag} must be a finite number {expected} in {unit}, got {text}")
    return value


def read_count(flag: str, text: str, most: int) -> int:
    """A whole-number option from 1 to ``most``."""
    if not re.fullmatch(r"\+?\d{1,12}", text.strip()) or not 1 <= int(text) <= most:
        raise LapsimError(f"{flag} must be a whole number from 1 to {most}, got {text!r}")
    return int(text)


def check_line_options(line: str | None, method: str | None, flag: str = "--optimize-line") -> None:
    """``method`` (given with ``flag``) names a racing-line method, and not with ``--line``."""
    from lapsim.optimize.methods import METHOD_NAMES

    if method is not None and method not in METHOD_NAMES:
        raise LapsimError(
            f"{flag} {method!r} is not a method; expected one of {', '.join(METHOD_NAMES)}"
        )
    if method is not None and line is not None:
        raise LapsimError(f"--line and {flag} exclude each other: give one")


def study_line_option(
    line: str | None, optimize_line: str | None = None, reoptimize_line: str | None = None
) -> str | None:
    """What a study's line options ask for: a method name or a file (``--line``, default
    :data:`STUDY_LINE_DEFAULT`; ``--optimize-line METHOD`` is ``--line METHOD``), or None
    with ``--reoptimize-line`` (a line for each car). Two of them together are refused."""
    check_line_options(line, optimize_line)
    check_line_options(line, reoptimize_line, "--reoptimize-line")
    if optimize_line is not None and reoptimize_line is not None:
        raise LapsimError("--optimize-line and --reoptimize-line exclude each other: give one")
    if reoptimize_line is not None:
        return None
    if optimize_line is not None:
        return optimize_line
    if line is None:
        return STUDY_LINE_DEFAULT
    if not line.strip():
        raise LapsimError("--line is empty: give a method (mincurv, centerline, ...) or a file")
    from pathlib import Path

    from lapsim.optimize.methods import METHOD_NAMES

    if line not in METHOD_NAMES and not Path(line).is_file():
        raise LapsimError(
            f"--line {line!r}: no such file, and not a method; expected a line file or one of "
            f"{', '.join(METHOD_NAMES)}"
        )
    return line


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
