"""``centerline``: the track's reference line as a racing line, the baseline every other
method must beat (the model and a measured figure: ``docs/methods/centerline.md``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.optimize.common import make_result, offset_to_lambda
from lapsim.optimize.diagnostics import Diagnostics
from lapsim.optimize.options import CenterlineOptions
from lapsim.optimize.result import LineStatus

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

__all__ = ["centerline"]

Progress = Callable[[dict[str, Any]], None]


def centerline(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    options: CenterlineOptions | None = None,
    **keywords: Any,
) -> LineResult[Diagnostics]:
    """The track's reference line, the baseline every other method must beat.

    That is lambda = w_left / (w_left + w_right) at every gate (offset 0), the exact middle
    of a gate (lambda = 0.5) only where the two widths are equal; ``margin`` and ``progress``
    are not used, and the method takes no options (:class:`CenterlineOptions` has none).

    Examples
    --------
    >>> from lapsim.io.track_catalog import load_track
    >>> from lapsim.io.vehicle_files import load_vehicle
    >>> centerline(load_track("fsg"), load_vehicle("fsae")).iterations
    0
    """
    started = time.perf_counter()
    CenterlineOptions.build(options, keywords)
    lam = offset_to_lambda(track, np.zeros(len(track.x)))
    return make_result(
        track,
        vehicle,
        "centerline",
        lam,
        status=LineStatus.CONVERGED,
        message="the track's reference line",
        iterations=0,
        started=started,
        diagnostics=Diagnostics(),
    )
