"""What the study commands share: a study's run folder with its car, track and line loaded,
the line a study drives (:func:`study_line`, computed once and written to ``line.csv``), and
the files every setup study writes."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from lapsim import interrupt
from lapsim.cli.running import argv, say_when_compiling


@contextmanager
def study_run(out, command, track, car, sets, step, line, resume: str | None = None) -> Iterator:
    """A study's run folder, with its car, track and ``--line`` file loaded:
    ``(folder, vehicle, track, line_data)`` (``line_data`` None unless ``line`` is a file:
    a method name is optimized later, :func:`study_line`); the folder is committed by the
    caller. With ``resume`` (the file that marks a resumable run), the folder takes up an
    earlier run (:class:`~lapsim.io.run_folder.RunFolder`)."""
    from lapsim.cli import outputs
    from lapsim.io import input_cache
    from lapsim.io.run_folder import RunFolder
    from lapsim.studies.line import is_method

    say_when_compiling()
    with RunFolder(out, command=command, argv=argv(), resume=resume) as folder:
        line_data = None if line is None or is_method(line) else outputs.read_line_file(line)
        vehicle = input_cache.vehicle(car, overrides=sets)
        trk = input_cache.track(track, step=step)
        yield folder, vehicle, trk, line_data


def study_line(trk, vehicle, line: str, line_data, spinner=None) -> Any:
    """The :class:`~lapsim.studies.line.StudyLine` a study drives: the ``--line`` file, or
    the method's line of the car as it is (optimized here, once; ``spinner`` shows it)."""
    from lapsim.cli import outputs
    from lapsim.studies.line import study_line as resolve

    if line_data is not None:
        return resolve(trk, vehicle, outputs.line_for(line_data, line, trk), line_label=line)
    if spinner is not None:
        spinner.update(f"{line} line of the car as it is")
    return resolve(trk, vehicle, line)


def write_line(folder, line, trk) -> None:
    """``line.csv`` of a line optimized for the study (``lapsim simulate --line`` drives it)."""
    if line is not None and line.optimized:
        from lapsim.io.csv_table import write_csv

        write_csv(folder.path / "line.csv", line.columns(trk))


def line_summary(line, reoptimize: str | None = None) -> dict[str, Any]:
    """The line's entries of a study's ``summary.json``: ``line`` (its name: ``mincurv``,
    ``centerline``, a file, ``re-optimized by METHOD``), ``line_description`` and, for a line
    optimized for the study, ``line_status``, ``line_length_m`` and ``line_file``."""
    if reoptimize is not None:
        return {
            "line": f"re-optimized by {reoptimize}",
            "line_description": f"a {reoptimize} line optimized for every car evaluated",
        }
    out = dict(line.summary())
    if line.optimized:
        out["line_file"] = "line.csv"
    return out


def gears_words(gears: str) -> str:
    """What a headline says of the gears driven, ``"(optimal gears)"``
    (:func:`lapsim.studies.schedules.gears_words`, imported when a study runs)."""
    from lapsim.studies.schedules import gears_words as words

    return words(gears)


def write_rows(path, rows: list[dict]) -> None:
    """A list of same-keyed dicts as a CSV table."""
    from lapsim.io.csv_table import write_csv

    write_csv(path, {k: [r[k] for r in rows] for k in rows[0]})


def write_study(folder, drawer, result, figure: tuple[str, str], track, car: bool = False) -> bool:
    """The files a setup study writes into ``folder``: ``evaluations.csv`` (every lap run, if
    any), ``lap.csv`` and ``corners.csv`` of ``result.lap``, ``line.csv`` of a line optimized
    for it (``result.line``), ``car.toml`` of ``result.vehicle`` (with ``car``), the study's
    figure ``(plot function, file name)`` and ``speed.png``. Returns whether the study was
    interrupted."""
    from lapsim.cli import outputs

    write_line(folder, result.line, track)
    ev = result.evaluations
    with outputs.drawing(drawer) as draw:  # drawn by a worker while the tables are written
        if ev:
            draw(figure[0], folder.path / figure[1], result)
        words = result.line.headline if result.line is not None else ""
        from lapsim.studies.schedules import driven_gears

        gears = driven_gears(result)
        if gears is not None:
            words = f"{words} {gears_words(gears)}".strip()
        draw("plot_drive", folder.path / "speed.png", result.lap, words)
        if ev:
            write_rows(folder.path / "evaluations.csv", ev)
        result.lap.to_csv(folder.path / "lap.csv")
        outputs.write_corners(folder.path / "corners.csv", result.lap)
        if car:
            from lapsim.io.vehicle_files import dump_vehicle_toml

            text = dump_vehicle_toml(result.vehicle)
            (folder.path / "car.toml").write_text(text, encoding="utf-8")
    return result.status == "interrupted" or interrupt.requested()
