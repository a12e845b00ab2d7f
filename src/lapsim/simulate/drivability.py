"""Can a human drive this lap? The places where it asks more of the driver than a driver has.

The lap simulation's driver is perfect: the pedals move as fast as the limits change, the
steering follows the line's curvature at once, and a gear change can follow the last one as
soon as the shift is over. :class:`DriverLimits` says what a human can do; :func:`demands`
lists every stretch of a lap that asks for more:

- ``steering``: the road-wheel steering angle (kinematic, ``atan(L kappa)``) changing faster
  than ``steering_rate``;
- ``throttle apply`` / ``throttle release``, ``brake apply`` / ``brake release``: a pedal
  moving faster than its rate (a share of full travel per second; the throttle not across a
  gear change, whose shift time is the driver's own lift and re-apply);
- ``pedal change``: from brake to throttle or back in less than ``pedal_change_time``;
- ``shift``: a gear change that begins less than ``shift_interval`` after the previous one.

Each demand gives where it starts and ends, what the lap asks for at most, and the limit.
Nothing here changes the lap: the lap a human can drive is :mod:`lapsim.simulate.driver`'s
(``simulate_lap(..., driver=limits)``, ``lapsim simulate --drivable``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from lapsim.simulate.result import LapResult


@dataclass(frozen=True)
class DriverLimits:
    """What a human driver can do; the defaults are a quick, practised amateur's."""

    steering_rate: float = 1.0  # road-wheel angle [rad/s] (about 14 rad/s at the wheel, 14:1)
    throttle_apply_rate: float = 5.0  # full travel in 0.2 s [1/s]
    throttle_release_rate: float = 10.0  # in 0.1 s [1/s]
    brake_apply_rate: float = 8.0  # in 0.125 s [1/s]
    brake_release_rate: float = 5.0  # in 0.2 s [1/s]
    pedal_change_time: float = 0.1  # from one pedal to the other [s]
    shift_interval: float = 0.3  # from the start of one shift to the next [s]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{f.name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{f.name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Demand:
    """One stretch of a lap that asks more of the driver than :class:`DriverLimits`."""

    kind: str  # "steering", "throttle apply", ..., "pedal change", "shift"
    start: float  # [m] from the start line
    end: float  # [m]
    asked: float  # the most the lap asks for there (a rate [1/s or rad/s], or a time [s])
    limit: float  # the driver's limit, same unit


def _rate_demands(
    kind: str,
    s: np.ndarray,
    t: np.ndarray,
    x: np.ndarray,
    limit: float,
    sign: float,
    skip: np.ndarray | None = None,
) -> list[Demand]:
    """Stretches where ``sign * dx/dt`` exceeds ``limit`` (not on the segments ``skip``)."""
    dt = np.diff(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(dt > 0.0, sign * np.diff(x) / dt, 0.0)
    if skip is not None:
        rate = np.where(skip, 0.0, rate)
    over = rate > limit * (1.0 + 1e-9)
    out = []
    edges = np.diff(np.concatenate([[0], over.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        out.append(Demand(kind, float(s[a]), float(s[b]), float(rate[a:b].max()), limit))
    return out


def demands(lap: LapResult, limits: DriverLimits | None = None) -> list[Demand]:
    """Every stretch of ``lap`` beyond ``limits`` (default :class:`DriverLimits`), in driving
    order (by where it starts)."""
    lim = limits or DriverLimits()
    s, t = np.asarray(lap.distance, float), np.asarray(lap.time, float)
    out = _rate_demands("steering", s, t, lap.steering, lim.steering_rate, 1.0)
    out += _rate_demands("steering", s, t, lap.steering, lim.steering_rate, -1.0)
    # a gear change is the driver's own lift and re-apply, in the car's shift time
    shifting = np.asarray(lap.shift) != 0
    in_shift = shifting[:-1] | shifting[1:]
    thr = lap.throttle
    out += _rate_demands("throttle apply", s, t, thr, lim.throttle_apply_rate, 1.0, in_shift)
    out += _rate_demands("throttle release", s, t, thr, lim.throttle_release_rate, -1.0, in_shift)
    out += _rate_demands("brake apply", s, t, lap.brake, lim.brake_apply_rate, 1.0)
    out += _rate_demands("brake release", s, t, lap.brake, lim.brake_release_rate, -1.0)
    # from one pedal to the other: the time between the last point on one and the first on
    # the other
    on = np.where(lap.brake > 0.0, -1, np.where(lap.throttle > 0.0, 1, 0))
    last_pedal, last_t, last_s = 0, -math.inf, 0.0
    for i in range(on.shape[0]):
        if on[i] == 0:
            continue
        if last_pedal != 0 and on[i] != last_pedal:
            gap = t[i] - last_t
            if gap < lim.pedal_change_time * (1.0 - 1e-9):
                out.append(
                    Demand("pedal change", last_s, float(s[i]), float(gap), lim.pedal_change_time)
                )
        last_pedal, last_t, last_s = int(on[i]), float(t[i]), float(s[i])
    # shifts: from the start of one to the next
    starts = np.flatnonzero(np.diff(lap.gear)) + 1
    for a, b in itertools.pairwise(starts):
        gap = float(t[b] - t[a])
        if gap < lim.shift_interval * (1.0 - 1e-9):
            out.append(Demand("shift", float(s[a]), float(s[b]), gap, lim.shift_interval))
    return sorted(out, key=lambda d: (d.start, d.kind))


def parse_limits(items: list[str], where: str = "--driver") -> DriverLimits:
    """``KEY=VALUE`` items (``steering_rate=0.8``, SI units) as :class:`DriverLimits`; an
    unknown key or a bad value is an error that names it and lists the keys."""
    from lapsim.errors import ConfigError

    names = [f.name for f in fields(DriverLimits)]
    values: dict[str, float] = {}
    for item in items:
        key, sep, text = str(item).partition("=")
        key = key.strip()
        if not sep or key not in names:
            raise ConfigError(
                f"{where} {item!r}: expected KEY=VALUE with KEY one of {', '.join(names)}"
            )
        try:
            values[key] = float(text)
        except ValueError:
            raise ConfigError(f"{where} {key}={text!r}: expected a number") from None
    try:
        return DriverLimits(**values)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def demand_columns(found: list[Demand]) -> dict[str, list]:
    """The columns of ``drivability.csv``."""
    return {
        "kind": [d.kind for d in found],
        "start_m": [d.start for d in found],
        "end_m": [d.end for d in found],
        "asked": [d.asked for d in found],
        "limit": [d.limit for d in found],
    }


def summary(found: list[Demand]) -> dict[str, int]:
    """How many demands of each kind (every kind listed, zero too)."""
    kinds = (
        "steering",
        "throttle apply",
        "throttle release",
        "brake apply",
        "brake release",
        "pedal change",
        "shift",
    )
    return {k: sum(1 for d in found if d.kind == k) for k in kinds}
