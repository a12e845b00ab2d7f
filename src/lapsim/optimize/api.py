"""`optimize_line`: one entry point for every racing-line method."""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import TYPE_CHECKING, Any

from lapsim import interrupt
from lapsim.optimize.methods import METHODS, build_options, check_method
from lapsim.optimize.options import OPTION_CLASSES

if TYPE_CHECKING:
    from lapsim.optimize.options import MethodOptions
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
    options: MethodOptions | None = None,
    **keywords: Any,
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
    options : MethodOptions, optional
        The method's options as one object (:mod:`lapsim.optimize.options`, e.g.
        ``GatesOptions(max_iter=5)``); keyword options are set on top of it.
    **keywords
        Method-specific options (the fields of the method's options class, listed in
        :data:`~lapsim.optimize.methods.OPTIONS`) and Python-only keywords such as ``solver``
        (:data:`~lapsim.optimize.methods.API_KEYWORDS`); an unknown one is an error that
        lists the valid ones, a bad value one that names it.

    Returns
    -------
    LineResult
    """
    check_method(method)
    api_keywords = {
        key: keywords.pop(key)
        for key in list(keywords)
        if key in OPTION_CLASSES[method].api_keywords
    }
    checked = build_options(method, keywords, options, api=True)
    module, name = METHODS[method]
    fn = getattr(import_module(module), name)
    with interrupt.catching_signals():
        return fn(track, vehicle, margin=margin, progress=progress, options=checked, **api_keywords)
