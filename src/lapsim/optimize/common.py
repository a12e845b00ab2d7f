"""Pieces every line-optimization method shares: lambda bounds, building the result."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.errors import ConfigError, TrackError
from lapsim.optimize.result import STATUSES, SUCCESSFUL, LineResult

if TYPE_CHECKING:
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

#: Default clearance between the car's side and the track edge. [m]
DEFAULT_MARGIN = 0.25


def grid_step(track: Track) -> float:
    """Station spacing of a uniformly spaced track; an open one has one interval fewer than
    it has stations. [m]"""
    return float(track.length / (len(track) if track.closed else len(track) - 1))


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
    status: str,
    message: str,
    iterations: int,
    started: float,
    history=(),
    extra: dict[str, Any] | None = None,
) -> LineResult:
    """Simulate the lap on the line through ``lam`` and wrap everything in a LineResult.

    ``started`` is the ``time.perf_counter()`` value when the method began.
    """
    from lapsim.simulate.lap import simulate_lap

    if status not in STATUSES:
        raise ValueError(f"unknown status {status!r}; expected one of {STATUSES}")
    lam = np.clip(np.asarray(lam, dtype=float), 0.0, 1.0)
    path = track.line(lam)
    lap = simulate_lap(path, vehicle, name=track.name)
    return LineResult(
        method=method,
        success=status in SUCCESSFUL,
        status=status,
        message=message,
        iterations=int(iterations),
        solve_time=time.perf_counter() - started,
        history=np.asarray(history, dtype=float),
        lam=lam,
        path=path,
        lap=lap,
        extra=dict(extra or {}),
    )
