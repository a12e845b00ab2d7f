"""The line a study drives: the car's minimum-curvature line unless told otherwise.

A setup answer depends on the line it is found on: the track's reference line is 10 % slower
than a racing line at Monza and 21 % at Norisring, and the tyre-pressure optimum, the rev-limit
sensitivity and the rest move with it. So every study (``sensitivity``, ``sweep``, ``setup
*``) drives, by default, the minimum-curvature line of the car as it is
(:func:`lapsim.optimize.api.optimize_line` with ``"mincurv"``), computed once per study and
driven by every car the study evaluates. :func:`study_line` resolves what was asked for into a
:class:`StudyLine`:

- ``None`` or ``"mincurv"``: the baseline car's minimum-curvature line (the default);
- ``"centerline"``: the track's reference line, as ``lapsim simulate`` drives it;
- another method name (``"shortest"``, ``"gates"``, ``"mintime"``): that method's line for the
  baseline car, computed once;
- an array: one lambda per gate, or an ``(n, 2)`` array of x/y points (a ``--line`` file);
- a ready :class:`StudyLine`: used as it is (a command computes the line once and hands it to
  the study, and writes it into its run folder as ``line.csv``).

The line is resolved to a :class:`~lapsim.track.path.Path` once, so that a study's laps do not
fit a spline through the line again for every car (that costs more than a lap).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.errors import ConfigError

if TYPE_CHECKING:
    from lapsim.track.path import Path
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

#: The line a study drives when none is given.
DEFAULT_LINE = "mincurv"
#: The track's reference line.
CENTERLINE = "centerline"


@dataclass(frozen=True, eq=False)
class StudyLine:
    """The line every lap of a study drives, resolved once.

    ``name`` is what ``summary.json`` records as ``line``: a method (``"mincurv"``,
    ``"centerline"``, ...), a file as given, ``"given line"`` (an array) or ``"given path"``
    (a study on a bare :class:`~lapsim.track.path.Path`). ``lam`` is the line as one lambda
    per gate when it has that form (an optimized line), else None; ``points`` its x/y points
    as given (a file of points), else None."""

    path: Path
    name: str
    description: str  # for people: "the mincurv line of the car as it is"
    optimized: bool = False  # optimized for the study (so it belongs in its run folder)
    status: str = ""  # the optimizer's status, for an optimized line
    lam: np.ndarray | None = None  # [-] one per gate
    points: np.ndarray | None = None  # [m] (n, 2), a line given as points

    @property
    def headline(self) -> str:
        """What a headline says: ``"on the mincurv line"``, ``"on the centre line"``, ``"on
        the line of runs/x/line.csv"``."""
        if self.name == CENTERLINE:
            return "on the centre line"
        if self.optimized:
            done = "" if self.status in ("", "converged") else f", {self.status}"
            return f"on the {self.name} line{done}"
        return f"on {self.description}"

    def summary(self) -> dict[str, Any]:
        """The line's entries of a study's ``summary.json``."""
        out: dict[str, Any] = {"line": self.name, "line_description": self.description}
        if self.optimized:
            out["line_status"] = self.status
            out["line_length_m"] = float(self.path.length)
        return out

    def columns(self, track: Track) -> dict[str, np.ndarray]:
        """``line.csv``'s columns (``distance_m, x_m, y_m, lambda``) of an optimized line, as
        ``lapsim optimize`` writes them (``lapsim simulate --line`` reads them back)."""
        if self.lam is None:
            raise ValueError(f"{self.name}: a line without lambda per gate has no line.csv")
        pts = track.gate_point(self.lam)
        ring = np.vstack([pts, pts[:1]]) if track.closed else pts
        seg = np.hypot(*np.diff(ring, axis=0).T)
        distance = np.concatenate([[0.0], np.cumsum(seg)])[: len(pts)]
        return {"distance_m": distance, "x_m": pts[:, 0], "y_m": pts[:, 1], "lambda": self.lam}


def restored(track: Track, saved: dict[str, Any]) -> StudyLine:
    """A line optimized earlier, from what :func:`lapsim.studies.sweep_state.line_record`
    kept of it (its name, status and lambda per gate)."""
    lam = np.asarray(saved["lambda"], dtype=float)
    name, status = str(saved["name"]), str(saved["status"])
    description = f"the {name} line of the car as it is ({status})"
    return StudyLine(track.line(lam), name, description, True, status, lam)


def is_method(line: Any) -> bool:
    """Whether ``line`` names a racing-line method (``"mincurv"``, ``"centerline"``, ...)."""
    from lapsim.optimize.methods import METHOD_NAMES

    return isinstance(line, str) and line in METHOD_NAMES


def study_line(
    where: Track | Path,
    vehicle: Vehicle,
    line: Any = None,
    *,
    line_label: str | None = None,
    margin: float | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> StudyLine:
    """The :class:`StudyLine` of ``line`` (see the module's text) for ``vehicle`` on ``where``.

    Parameters
    ----------
    where : Track or Path
        A track, or a bare path (which is then the line: ``line`` must be None).
    vehicle : Vehicle
        The car as it is: an optimized line is its line.
    line : None, str, array_like or StudyLine
        What to drive; default the baseline car's minimum-curvature line.
    line_label : str, optional
        What to call a given line in messages and the summary (the file it was read from).
    margin : float, optional
        Clearance to the edges for an optimized line (default as ``optimize_line``'s). [m]
    progress : callable, optional
        Passed to the optimizer.
    """
    from lapsim.simulate.lap import _resolve_path
    from lapsim.track.track import Track

    if isinstance(line, StudyLine):
        return line
    if not isinstance(where, Track):
        if line is not None:
            raise ConfigError(
                "a study on a bare path drives that path: give a Track to drive another line"
            )
        return StudyLine(where, "given path", "the given path")
    if line is None:
        line = DEFAULT_LINE
    if isinstance(line, str):
        if not is_method(line):
            from lapsim.optimize.methods import METHOD_NAMES

            raise ConfigError(
                f"line {line!r}: expected a racing-line method ({', '.join(METHOD_NAMES)}), "
                "lambda per gate or x/y points"
            )
        if line == CENTERLINE:
            return StudyLine(where.centerline, CENTERLINE, "the centre line")
        from lapsim.optimize.api import optimize_line

        result = optimize_line(where, vehicle, line, margin=margin, progress=progress)
        status = str(result.status.value)
        return StudyLine(
            where.line(result.lam),
            line,
            f"the {line} line of the car as it is ({status})",
            True,
            status,
            np.asarray(result.lam, dtype=float),
        )
    arr = np.asarray(line, dtype=float)
    name = line_label or "given line"
    path = _resolve_path(where, arr, line_label)[0]
    described = f"the line of {line_label}" if line_label else "the given line"
    if arr.ndim == 1:
        return StudyLine(path, name, described, lam=arr)
    return StudyLine(path, name, described, points=arr)


__all__ = ["CENTERLINE", "DEFAULT_LINE", "StudyLine", "is_method", "restored", "study_line"]
