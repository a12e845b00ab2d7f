"""What the study commands share: a study's run folder with its car, track and line loaded,
the line a setup study drives, and the files every setup study writes."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from lapsim import interrupt
from lapsim.cli.running import argv, say_when_compiling


@contextmanager
def study_run(out, command, track, car, sets, step, line, resume: str | None = None) -> Iterator:
    """A study's run folder, with its car, track and ``--line`` file loaded:
    ``(folder, vehicle, track, line_data)``; the folder is committed by the caller. With
    ``resume`` (the file that marks a resumable run), the folder takes up an earlier run
    (:class:`~lapsim.io.run_folder.RunFolder`)."""
    from lapsim.cli import outputs
    from lapsim.io.run_folder import RunFolder
    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle

    say_when_compiling()
    with RunFolder(out, command=command, argv=argv(), resume=resume) as folder:
        line_data = outputs.read_line_file(line)
        vehicle = load_vehicle(car, overrides=sets)
        trk = load_track(track, step=step)
        yield folder, vehicle, trk, line_data


def study_line(trk, vehicle, line, optimize_line, line_data) -> tuple[Any, str]:
    """The line a setup study drives, and what to call it."""
    from lapsim.cli import outputs

    if optimize_line is None:
        return outputs.line_for(line_data, line, trk), line or "reference"
    from lapsim.optimize.api import optimize_line as optimize

    result = optimize(trk, vehicle, optimize_line)
    return result.lam, f"optimized by {optimize_line} ({result.status})"


def write_rows(path, rows: list[dict]) -> None:
    """A list of same-keyed dicts as a CSV table."""
    from lapsim.io.csv_table import write_csv

    write_csv(path, {k: [r[k] for r in rows] for k in rows[0]})


def write_study(folder, drawer, result, figure: tuple[str, str], car: bool = False) -> bool:
    """The files a setup study writes into ``folder``: ``evaluations.csv`` (every lap run, if
    any), ``lap.csv`` and ``corners.csv`` of ``result.lap``, ``car.toml`` of
    ``result.vehicle`` (with ``car``), the study's figure ``(plot function, file name)`` and
    ``speed.png``. Returns whether the study was interrupted."""
    from lapsim.cli import outputs

    ev = result.evaluations
    with outputs.drawing(drawer) as draw:  # drawn by a worker while the tables are written
        if ev:
            draw(figure[0], folder.path / figure[1], result)
        draw("plot_drive", folder.path / "speed.png", result.lap)
        if ev:
            write_rows(folder.path / "evaluations.csv", ev)
        result.lap.to_csv(folder.path / "lap.csv")
        outputs.write_corners(folder.path / "corners.csv", result.lap)
        if car:
            from lapsim.io.vehicle_files import dump_vehicle_toml

            text = dump_vehicle_toml(result.vehicle)
            (folder.path / "car.toml").write_text(text, encoding="utf-8")
    return result.status == "interrupted" or interrupt.requested()
