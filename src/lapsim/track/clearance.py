"""Whether a car fits a track, and where its centre may go: the clearance to the edges.

This is the car-fit check that the lap simulation and every racing-line method share.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lapsim.errors import ConfigError, TrackError

if TYPE_CHECKING:
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

#: Default clearance between the car's side and the track edge. [m]
DEFAULT_MARGIN = 0.25


def check_margin(margin: float | None) -> float:
    """The clearance to the edges, checked: a finite number >= 0 (None: the default). [m]"""
    if margin is None:
        return DEFAULT_MARGIN
    try:
        value = float(margin)
    except (TypeError, ValueError):
        raise ConfigError(f"margin must be a number of metres >= 0, got {margin!r}") from None
    if not (np.isfinite(value) and value >= 0.0):
        raise ConfigError(f"margin must be a finite number of metres >= 0, got {margin!r}")
    return value


def lateral_limits(track: Track, vehicle: Vehicle, margin: float | None = None):
    """Allowed lateral offsets of the car's centre from the reference line at each gate.

    This is the car-fit check of every method and of :func:`lapsim.simulate_lap`: a car
    whose width plus twice the margin exceeds the track's width at some gate is refused
    there (a TrackError naming the track, the place and both widths).

    Parameters
    ----------
    track : Track
    vehicle : Vehicle
    margin : float, optional
        Clearance between the car's side and each edge, finite and >= 0; default
        :data:`DEFAULT_MARGIN`. [m]

    Returns
    -------
    (n_min, n_max) : tuple of ndarray
        Offsets positive to the left, so the car's centre must satisfy
        ``-width_right + half_width + margin <= n <= width_left - half_width - margin``. [m]
    """
    margin = check_margin(margin)
    clearance = 0.5 * vehicle.chassis.width + margin
    n_max = track.width_left - clearance
    n_min = -track.width_right + clearance
    bad = np.flatnonzero(n_max < n_min)
    if bad.size:
        i = int(np.argmin(track.width_left + track.width_right))
        needed = vehicle.chassis.width + 2 * margin
        plus = f" plus twice the margin ({margin:.2f} m)" if margin > 0 else ""
        raise TrackError(
            f"{track.name}: the car does not fit: the track is "
            f"{track.width_left[i] + track.width_right[i]:.2f} m wide at s = "
            f"{track.distance[i]:.1f} m, narrower than the car ({vehicle.chassis.width:.2f} m)"
            f"{plus}, {needed:.2f} m"
        )
    return n_min, n_max
