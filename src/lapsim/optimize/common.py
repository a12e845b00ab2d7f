"""Pieces every line-optimization method shares: lambda bounds, building the result.

The clearance to the edges (:func:`lateral_limits`) is the car-fit check of
:mod:`lapsim.track.clearance`, shared with the lap simulation.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from lapsim.optimize.diagnostics import Diagnostics
from lapsim.optimize.result import LineResult, LineStatus
from lapsim.track.clearance import DEFAULT_MARGIN, check_margin, lateral_limits

__all__ = ["DEFAULT_MARGIN", "check_margin", "lateral_limits"]

if TYPE_CHECKING:
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

D = TypeVar("D", bound=Diagnostics)


def grid_step(track: Track) -> float:
    """Station spacing of a uniformly spaced track; an open one has one interval fewer than
    it has stations. [m]"""
    return float(track.length / (len(track) if track.closed else len(track) - 1))


def lambda_limits(track: Track, vehicle: Vehicle, margin: float | None = None):
    """The bounds of :func:`lateral_limits` as lambda per gate (0 = left edge, 1 = right). [-]"""
    n_min, n_max = lateral_limits(track, vehicle, margin)
    return offset_to_lambda(track, n_max), offset_to_lambda(track, n_min)


def offset_to_lambda(track: Track, offset) -> np.ndarray:
    """Lambda of the point at lateral ``offset`` (left positive) from the reference line. [-]"""
    width = track.width_left + track.width_right
    return (track.width_left - np.asarray(offset, dtype=float)) / width


def lambda_to_offset(track: Track, lam) -> np.ndarray:
    """Lateral offset (left positive) from the reference line of the point at ``lam``. [m]"""
    width = track.width_left + track.width_right
    return track.width_left - np.asarray(lam, dtype=float) * width


def make_result(
    track: Track,
    vehicle: Vehicle,
    method: str,
    lam,
    *,
    status: LineStatus,
    message: str,
    iterations: int,
    started: float,
    diagnostics: D,
    history=(),
    gears=None,
    lap=None,
) -> LineResult[D]:
    """Simulate the lap on the line through ``lam`` and wrap everything in a LineResult.

    ``started`` is the ``time.perf_counter()`` value when the method began; ``gears`` the
    gear schedule of the lap simulation (:func:`~lapsim.simulate.lap.simulate_lap`'s);
    ``lap``, if given, that lap simulation already driven on ``track.line(lam)`` with
    ``gears`` (a least-time schedule takes seconds to find, so it is not found twice).
    """
    from lapsim.simulate.lap import simulate_lap

    status = LineStatus(status)
    lam = np.clip(np.asarray(lam, dtype=float), 0.0, 1.0)
    path = track.line(lam)
    if lap is None:
        lap = simulate_lap(path, vehicle, name=track.name, gears=gears)
    return LineResult(
        method=method,
        status=status,
        message=message,
        iterations=int(iterations),
        solve_time=time.perf_counter() - started,
        history=np.asarray(history, dtype=float),
        lam=lam,
        path=path,
        lap=lap,
        diagnostics=diagnostics,
    )
