"""`optimize_line`: one entry point for every racing-line method."""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import TYPE_CHECKING, Any

from lapsim import interrupt
from lapsim.optimize.methods import METHODS, check_options

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

Progress = Callable[[dict[str, Any]], None]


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
        Method-specific options (:data:`~lapsim.optimize.methods.OPTIONS`) and Python-only
        keywords such as ``solver`` (:data:`~lapsim.optimize.methods.API_KEYWORDS`); an
        unknown one is an error.

    Returns
    -------
    LineResult
    """
    check_options(method, options, api=True)
    module, name = METHODS[method]
    fn = getattr(import_module(module), name)
    with interrupt.catching_signals():
        return fn(track, vehicle, margin=margin, progress=progress, **options)
