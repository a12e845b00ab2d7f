"""`optimize_line`: one entry point for every racing-line method."""

from __future__ import annotations

import time
from collections.abc import Callable
from importlib import import_module
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim import interrupt
from lapsim.optimize.common import make_result, offset_to_lambda
from lapsim.optimize.methods import METHODS, check_options
from lapsim.optimize.result import LineResult

if TYPE_CHECKING:
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

Progress = Callable[[dict[str, Any]], None]


def centerline(
    track: Track, vehicle: Vehicle, *, margin: float | None = None, progress: Progress | None = None
) -> LineResult:
    """The track's reference line, the baseline every other method must beat.

    On tracks with equal widths to both sides this is lambda = 0.5 at every gate. Where the
    widths differ (the racetrack-database circuits, whose widths come from satellite images and
    are noisy) it is the reference line of the file, lambda = w_left / (w_left + w_right): the
    exact middle of every gate follows the width noise and is a much slower line (Monza with
    the formula car: 105.1 s against 93.3 s).
    """
    started = time.perf_counter()
    lam = offset_to_lambda(track, np.zeros(len(track.x)))
    return make_result(
        track, vehicle, "centerline", lam, status="converged",
        message="the track's reference line", iterations=0, started=started,
    )


def optimize_line(
    track: Track,
    vehicle: Vehicle,
    method: str = "mincurv",
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    **options: Any,
) -> LineResult:
    """Find a racing line on ``track`` for ``vehicle``.

    Parameters
    ----------
    track : Track
        The track; the line is described by one lambda per gate.
    vehicle : Vehicle
        The car (its width sets the clearance to the edges).
    method : {"centerline", "shortest", "mincurv", "gates", "mintime"}
        The method; see :mod:`lapsim.optimize`.
    margin : float, optional
        Clearance between the car's side and the edge, default 0.25 m. [m]
    progress : callable, optional
        Called with a dict (``iteration``, ``lap_time``, ``message``, ...) as the solve goes.
    **options
        Method-specific options; an unknown one is an error.

    Returns
    -------
    LineResult
    """
    check_options(method, options)
    module, name = METHODS[method]
    fn = getattr(import_module(module), name)
    with interrupt.catching_signals():
        return fn(track, vehicle, margin=margin, progress=progress, **options)
