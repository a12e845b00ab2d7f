"""What the commands read from their options and write into a run folder.

Every writer here writes into the run's temporary folder (:attr:`RunFolder.path`); the folder
is moved into place whole, so the writers need no atomic tricks of their own.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lapsim.errors import LapsimError

if TYPE_CHECKING:
    import numpy as np

    from lapsim.cli.figures import Figures
    from lapsim.optimize.result import LineResult
    from lapsim.simulate.drivability import DriverLimits
    from lapsim.simulate.result import LapResult
    from lapsim.track.track import Track

#: Most ``--set`` and ``--option`` values on one command line.
MAX_ITEMS = 200


def parse_sets(values: list[str]) -> list[str]:
    """``--set KEY=VALUE`` items, checked for their shape (the car checks keys and values)."""
    if len(values) > MAX_ITEMS:
        raise LapsimError(f"--set is given {len(values)} times; at most {MAX_ITEMS}")
    for item in values:
        key, sep, _ = item.partition("=")
        if not sep or not key.strip():
            raise LapsimError(
                f"--set takes KEY=VALUE (e.g. engine.rev_limit=7100rpm), got {item!r}"
            )
    return values


def parse_options(values: list[str]) -> dict[str, Any]:
    """``--option KEY=VALUE`` items as a dict; values are Python literals (numbers, strings,
    True/False/None) or else plain strings."""
    import ast

    if len(values) > MAX_ITEMS:
        raise LapsimError(f"--option is given {len(values)} times; at most {MAX_ITEMS}")
    out: dict[str, Any] = {}
    for item in values:
        key, sep, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not sep or not key:
            raise LapsimError(f"--option takes KEY=VALUE (e.g. max_iter=50), got {item!r}")
        if key in out:
            raise LapsimError(f"--option {key} is given twice")
        if len(raw) > 1000:
            raise LapsimError(
                f"--option {key}: the value is {len(raw)} characters long; at most 1000"
            )
        try:
            value = ast.literal_eval(raw)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            value = raw
        if not isinstance(value, (bool, int, float, str, type(None))):
            value = raw  # a list or dict literal: the methods take a plain string instead
        if isinstance(value, float) and not math.isfinite(value):
            raise LapsimError(f"--option {key} must be a finite number, got {raw}")
        out[key] = value
    return out


def read_line_file(line: str | None) -> dict[str, np.ndarray] | None:
    """The ``--line`` file's columns (read before the track is built: a bad file fails fast)."""
    if line is None:
        return None
    from lapsim.io.line_files import read_line

    return read_line(line)


def line_for(
    data: dict[str, np.ndarray] | None, line: str | None, track: Track
) -> np.ndarray | None:
    """The ``--line`` file's line as lambda per gate (same step as the track) or x, y points."""
    if data is None:
        return None
    import numpy as np

    if "lambda" in data and data["lambda"].shape[0] == track.x.shape[0]:
        return data["lambda"]
    if "x" in data:
        return np.column_stack([data["x"], data["y"]])
    raise LapsimError(
        f"{line}: {data['lambda'].shape[0]} lambda values but the track has {track.x.shape[0]} "
        "gates at this step; add x_m,y_m columns or use the same --step-m"
    )


def write_corners(path: Path, lap: LapResult) -> None:
    """``corners.csv``: each corner of the lap with the driver's marks
    (:mod:`lapsim.simulate.corners`)."""
    from lapsim.io.csv_table import write_csv
    from lapsim.simulate.corners import corner_columns, find_corners

    write_csv(path, corner_columns(find_corners(lap)))


def write_drivability(path: Path, lap: LapResult, driver: DriverLimits | None) -> dict[str, Any]:
    """``drivability.csv``: where the lap asks more than a human driver can
    (:mod:`lapsim.simulate.drivability`); returns the counts per kind and the limits."""
    from dataclasses import asdict

    from lapsim.io.csv_table import write_csv
    from lapsim.simulate import drivability

    limits = driver or drivability.DriverLimits()
    found = drivability.demands(lap, limits)
    write_csv(path, drivability.demand_columns(found))
    return {"demands": drivability.summary(found), "limits": asdict(limits)}


def write_json(path: Path, data: dict[str, Any] | list[Any]) -> None:
    """``data`` as indented JSON (NumPy scalars as floats)."""
    path.write_text(json.dumps(data, indent=2, default=float) + "\n", encoding="utf-8")


@contextmanager
def drawing(figures: Figures | None) -> Iterator[Callable[..., None]]:
    """``draw(figure, path, *args)`` for the block (nothing without ``figures``), and every
    figure written when it ends, even when it raises (so nothing is drawn into a run folder
    after it was given up)."""
    if figures is None:
        yield lambda *args: None
        return
    try:
        yield figures.draw
    except BaseException:
        with suppress(Exception):
            figures.wait()
        raise
    figures.wait()


def write_simulation(
    folder: Path,
    lap: LapResult,
    track: Track,
    line: str | None,
    figures: Figures | None,
    driver: DriverLimits | None = None,
) -> dict[str, Any]:
    """``lap.csv``, ``corners.csv``, ``drivability.csv`` (against ``driver``, default limits)
    and the plots of a simulated lap (drawn by ``figures``, none if ``None``); returns its
    summary (not yet written)."""
    folder.mkdir(parents=True, exist_ok=True)
    with drawing(figures) as draw:  # first: a worker draws them while the tables are written
        draw("plot_track_speed", folder / "track_speed.png", lap, track)
        draw("plot_drive", folder / "speed.png", lap)
        if lap.suspension is not None:
            draw("plot_travel", folder / "travel.png", lap)
        lap.to_csv(folder / "lap.csv")
        write_corners(folder / "corners.csv", lap)
        summary = lap.summary()
        summary["drivability"] = write_drivability(folder / "drivability.csv", lap, driver)
        summary["step_m"] = float(track.step)
        summary["line"] = str(line) if line is not None else "centerline"
    return summary


def drivable_summary(lap: LapResult, perfect: LapResult) -> dict[str, Any]:
    """The ``drivable`` entry of ``summary.json``: the drivable lap against the perfect
    driver's on the same line (its limits are the ``drivability`` entry's)."""
    return {
        "lap_time_s": float(lap.lap_time),
        "perfect_lap_time_s": float(perfect.lap_time),
        "cost_s": float(lap.lap_time - perfect.lap_time),
    }


def write_line_run(
    folder: Path, result: LineResult, track: Track, figures: Figures | None
) -> dict[str, Any]:
    """``line.csv``, ``lap.csv``, ``corners.csv``, ``drivability.csv`` (default driver limits)
    and the plots of an optimized line (drawn by ``figures``, none if ``None``); returns its
    summary (not yet written)."""
    import numpy as np

    folder.mkdir(parents=True, exist_ok=True)
    with drawing(figures) as draw:  # first: a worker draws them while the tables are written
        draw("plot_line", folder / "track_line.png", result, track)
        draw("plot_drive", folder / "speed.png", result.lap)
        draw("plot_convergence", folder / "convergence.png", result)
        result.line_to_csv(folder / "line.csv", track)
        result.lap.to_csv(folder / "lap.csv")
        write_corners(folder / "corners.csv", result.lap)
        summary = result.summary()
        drivable = write_drivability(folder / "drivability.csv", result.lap, None)
        summary.update({k: v for k, v in result.lap.summary().items() if k not in summary})
        summary["step_m"] = float(track.step)
        summary["lambda_min"] = float(np.min(result.lam))
        summary["lambda_max"] = float(np.max(result.lam))
        summary["drivability"] = drivable
    return summary


def write_comparison(rows: list[dict[str, Any]], folder: Path) -> None:
    """``comparison.csv`` and ``comparison.json`` of ``--method all``, and a table on stdout."""
    import pandas as pd
    from rich.console import Console
    from rich.table import Table

    cols = ["method", "lap_time_s", "success", "status", "iterations", "solve_time_s"]
    df = pd.DataFrame([{c: r.get(c) for c in cols} for r in rows])
    base = df.loc[df["method"] == "centerline", "lap_time_s"]
    if len(base):
        df["delta_to_centerline_s"] = df["lap_time_s"] - float(base.iloc[0])
    df.to_csv(folder / "comparison.csv", index=False, float_format="%.6f")
    write_json(folder / "comparison.json", rows)
    table = Table(title="racing-line methods")
    for c in df.columns:
        table.add_column(c.replace("_s", " s").replace("_", " "))
    for _, r in df.iterrows():
        table.add_row(*[f"{v:.3f}" if isinstance(v, float) else str(v) for v in r])
    Console(width=140).print(table)


def progress_to(spinner, name: str):
    """A progress callback that shows the iteration and lap time on a rich status line."""
    from rich.markup import escape

    def progress(info: dict[str, Any]) -> None:
        lap = info.get("lap_time")
        text = f"{name}: iteration {info.get('iteration', '?')}"
        if lap is not None:
            text += f", lap {lap:.3f} s"
        if info.get("message"):
            text += f" ({info['message']})"
        spinner.update(escape(text))

    return progress
