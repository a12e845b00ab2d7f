"""The corners of a simulated lap and what the driver does in each: a driver's table.

Corners are found from the line's curvature: a corner is a stretch where the curvature,
averaged over :data:`SMOOTHING` metres, stays above ``1 / max_radius`` one way (a chicane is
two corners), at least :data:`MIN_LENGTH` long; stretches of one direction less than
:data:`JOIN_GAP` apart are one corner (a double apex). They are numbered in driving order from
the start line; on a closed lap a corner across the line is the last one (its positions are
distances from the line, so its exit comes before its turn-in).

For each corner, from the lap's pedal traces: turn-in (where the curvature rises past the
threshold), apex (the tightest point), exit, the minimum speed in the corner with its gear,
the brake point and brake release (the braking that ends at or before the minimum speed,
after the previous corner), and throttle pick-up (the first throttle after the minimum
speed; in a corner taken at the grip limit that is the throttle that holds the speed). A
corner taken without braking has no brake point (``nan``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult

#: Corners are tighter than this radius by default. [m]
MAX_RADIUS = 250.0
#: Window of the running mean of the curvature. [m]
SMOOTHING = 10.0
#: Shortest corner. [m]
MIN_LENGTH = 5.0
#: Stretches of one direction closer than this are one corner. [m]
JOIN_GAP = 15.0
#: Throttle above this share is "on the throttle". [-]
THROTTLE_ON = 0.05


@dataclass(frozen=True)
class Corner:
    """One corner of a lap; positions are distances from the start line [m]."""

    number: int  # 1, 2, ... in driving order
    direction: str  # "left" or "right"
    turn_in: float  # [m]
    apex: float  # [m] the tightest point
    exit: float  # [m] where the curvature falls back below the threshold
    radius: float  # [m] at the apex
    brake_point: float  # [m] nan without braking
    brake_release: float  # [m] nan without braking
    throttle_pickup: float  # [m] nan if the lap ends first
    min_speed: float  # [m/s]
    min_speed_at: float  # [m]
    gear: int  # at the minimum speed, 1 = first


def _running_mean(values: np.ndarray, width: int, closed: bool) -> np.ndarray:
    if width <= 1:
        return values.copy()
    half = width // 2
    padded = np.pad(values, half, mode="wrap" if closed else "edge")
    kernel = np.full(2 * half + 1, 1.0 / (2 * half + 1))
    return np.convolve(padded, kernel, mode="valid")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def find_corners(lap: LapResult, max_radius: float = MAX_RADIUS) -> list[Corner]:
    """The corners of ``lap`` tighter than ``max_radius`` [m], in driving order."""
    if not max_radius > 0.0:
        raise ValueError(f"max_radius must be > 0 m, got {max_radius}")
    s = np.asarray(lap.distance, dtype=float)
    n = s.shape[0]
    if n < 3:
        return []
    step = float(np.median(np.diff(s)))
    kappa = _running_mean(
        np.asarray(lap.curvature, float), int(round(SMOOTHING / step)), lap.closed
    )
    limit = 1.0 / max_radius
    stretches: list[tuple[int, int, int]] = []  # first, last, sign
    for sign in (1, -1):
        for a, b in _runs(sign * kappa > limit):
            stretches.append((a, b, sign))
    stretches.sort()
    # a stretch across the start line of a closed lap: one corner, the last
    if lap.closed and len(stretches) > 1:
        a0, b0, s0 = stretches[0]
        a1, b1, s1 = stretches[-1]
        if a0 == 0 and b1 == n - 1 and s0 == s1:
            stretches = stretches[1:-1] + [(a1, b0 + n, s0)]
    joined: list[list[int]] = []
    for a, b, sign in stretches:
        if joined and joined[-1][2] == sign and (a - joined[-1][1]) * step < JOIN_GAP:
            joined[-1][1] = b
        else:
            joined.append([a, b, sign])
    corners: list[Corner] = []
    previous_exit = -1  # index (unwrapped) where the last corner ended
    for a, b, sign in joined:
        if (b - a + 1) * step < MIN_LENGTH:
            continue
        idx = np.arange(a, b + 1) % n
        apex_i = int(idx[np.argmax(sign * kappa[idx])])
        corners.append(_corner(lap, s, len(corners) + 1, sign, a, b, apex_i, previous_exit))
        previous_exit = b
    return corners


def _corner(lap, s, number, sign, a, b, apex_i, previous_exit) -> Corner:
    n = s.shape[0]

    def at(k: int) -> float:  # distance from the start line of an index (wrapped on a lap)
        return float(s[k % n])

    nan = float("nan")
    # the slowest point of the corner; its braking starts after the previous corner
    lo = previous_exit + 1
    window = np.arange(a, b + 1)
    k_min = int(window[int(np.argmin(lap.speed[window % n]))])
    # the braking that ends at or before the slowest point, after the previous corner
    brake_point = brake_release = nan
    k = k_min
    while k > lo and lap.brake[k % n] <= 0.0:
        k -= 1
    if lap.brake[k % n] > 0.0 and k >= lo:
        release = k
        while k - 1 >= lo and lap.brake[(k - 1) % n] > 0.0:
            k -= 1
        brake_point, brake_release = at(k), at(release)
    # the first throttle after the slowest point
    pickup = nan
    last = k_min + (n if lap.closed else n - 1 - k_min)
    for k in range(k_min, last):
        if lap.throttle[k % n] > THROTTLE_ON and lap.brake[k % n] <= 0.0:
            pickup = at(k)
            break
        if not lap.closed and k >= n - 1:
            break
    kappa_apex = abs(float(lap.curvature[apex_i]))
    return Corner(
        number=number,
        direction="left" if sign > 0 else "right",
        turn_in=at(a),
        apex=float(s[apex_i]),
        exit=at(b),
        radius=1.0 / kappa_apex if kappa_apex > 0 else float("inf"),
        brake_point=brake_point,
        brake_release=brake_release,
        throttle_pickup=pickup,
        min_speed=float(lap.speed[k_min % n]),
        min_speed_at=at(k_min),
        gear=int(lap.gear[k_min % n]),
    )


def corner_columns(corners: list[Corner]) -> dict[str, list]:
    """The columns of ``corners.csv`` (SI, unit-suffixed names)."""
    return {
        "corner": [c.number for c in corners],
        "direction": [c.direction for c in corners],
        "brake_point_m": [c.brake_point for c in corners],
        "brake_release_m": [c.brake_release for c in corners],
        "turn_in_m": [c.turn_in for c in corners],
        "apex_m": [c.apex for c in corners],
        "exit_m": [c.exit for c in corners],
        "radius_m": [c.radius for c in corners],
        "min_speed_mps": [c.min_speed for c in corners],
        "min_speed_at_m": [c.min_speed_at for c in corners],
        "gear": [c.gear for c in corners],
        "throttle_pickup_m": [c.throttle_pickup for c in corners],
    }
