"""The result of a racing-line optimization."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np

from lapsim.io.atomic import atomic_path
from lapsim.io.csv_table import write_csv

if TYPE_CHECKING:
    import os

    import pandas as pd

    from lapsim.optimize.diagnostics import Diagnostics
    from lapsim.simulate.result import LapResult
    from lapsim.track.path import Path


class LineStatus(StrEnum):
    """How a method ended (:attr:`LineResult.status`); a member equals its text
    (``LineStatus.CONVERGED == "converged"``), which ``summary.json`` carries."""

    CONVERGED = "converged"  # the method's own convergence test holds
    MAX_ITERATIONS = "max_iterations"  # stopped at the iteration limit; the best line so far
    INTERRUPTED = "interrupted"  # Ctrl-C or a callback asked to stop; the best line so far
    SOLVER_FAILED = "solver_failed"  # the QP/NLP solver reported failure; the best line so far
    NOT_IMPROVED = "not_improved"  # finished, but no better than the starting line
    STALLED = "stalled"  # no step gains though the gradient promises one (a discrete switch)


#: Statuses that end a method by its own stopping rule (``LineResult.success``). A stall is
#: one: ``gates`` stops, as an Armijo search must, when even its smallest step along the
#: gradient gains nothing; the lap time is piecewise smooth (a gear change moves with the
#: line), and the status and message say that this, not a small gradient, ended it.
SUCCESSFUL = (LineStatus.CONVERGED, LineStatus.STALLED)

D = TypeVar("D", bound="Diagnostics")


@dataclass(frozen=True, slots=True, eq=False)
class LineResult(Generic[D]):
    """A racing line found by one method, and the lap simulated on it.

    A failed or interrupted solve still returns the best line found, with ``success=False``
    and a ``status``/``message`` that say what happened. ``diagnostics`` holds the method's
    own figures (:mod:`lapsim.optimize.diagnostics`, e.g. ``GatesDiagnostics.local_minima``).
    """

    method: str
    status: LineStatus
    message: str
    iterations: int
    solve_time: float  # [s] wall-clock time of the whole method, imports excluded
    history: np.ndarray  # [s] lap time per iteration where it applies (else empty)
    lam: np.ndarray  # [-] lambda per gate of the track (0 = left boundary, 1 = right)
    path: Path  # the line, resampled at the track's step
    lap: LapResult  # the lap simulation on ``path``
    diagnostics: D  # the method's own figures

    @property
    def success(self) -> bool:
        """Whether the method ended by its own stopping rule (``status`` in SUCCESSFUL)."""
        return self.status in SUCCESSFUL

    @property
    def extra(self) -> dict[str, Any]:
        """The diagnostics as ``summary.json`` gives them (the keys with their units), a new
        dict on every call: for scripts written against the former dict of figures."""
        return self.diagnostics.summary()

    @property
    def lap_time(self) -> float:
        """Lap time of the lap simulation on the line. [s]"""
        return float(self.lap.lap_time)

    @property
    def solve_time_s(self) -> float:
        """``solve_time`` under the name ``summary()`` and ``summary.json`` give it. [s]"""
        return float(self.solve_time)

    def line_columns(self, track) -> dict[str, np.ndarray]:
        """The line at the gates: ``distance_m, x_m, y_m, lambda`` (distance along the line)."""
        pts = track.gate_point(self.lam)
        seg = np.hypot(*np.diff(np.vstack([pts, pts[:1]]) if track.closed else pts, axis=0).T)
        distance = np.concatenate([[0.0], np.cumsum(seg)])[: len(pts)]
        return {"distance_m": distance, "x_m": pts[:, 0], "y_m": pts[:, 1], "lambda": self.lam}

    def line_dataframe(self, track) -> pd.DataFrame:
        """:meth:`line_columns` as a DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.line_columns(track))

    def line_to_csv(self, path: str | os.PathLike[str], track) -> None:
        """Write :meth:`line_columns` as CSV (10 significant digits), atomically; the bytes of
        ``line_dataframe(track).to_csv(path, index=False, float_format="%.10g")``."""
        with atomic_path(path) as tmp:
            write_csv(tmp, self.line_columns(track))

    def summary(self) -> dict[str, Any]:
        """Headline figures, JSON-ready."""
        out = {
            "method": self.method,
            "lap_time_s": self.lap_time,
            "success": bool(self.success),
            "status": self.status.value,
            "message": self.message,
            "iterations": int(self.iterations),
            "solve_time_s": float(self.solve_time),
            "history_s": [float(t) for t in self.history],
            "line_length_m": float(self.path.length),
        }
        out.update(self.diagnostics.summary())
        return out
