"""Options of the ``gates`` method: their defaults and checks."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from lapsim.errors import LapsimError

STARTS = ("centre", "inside", "outside", "mincurv")
#: Default spacing of the design gates by track kind. [m]
DEFAULT_GATE_STEP = {"circuit": 10.0, "fs": 2.0}
#: Design gates per sector for the sector steps (:func:`.descent._sector_steps`).
SECTOR_GATES = 16
#: Default smoothing length of the descent metric, in design-gate spacings. [-]
SMOOTHING_GATES = 2.0


@dataclass(frozen=True, slots=True)
class _Options:
    gate_step: float
    starts: tuple
    max_iter: int
    tol: float
    step_tol: float
    max_time: float | None
    direction: str
    distinct_tol: float
    smoothing: float
    sector: int
    workers: int


def _number(track, name, value, *, zero_ok: bool = False) -> float:
    """A finite option value > 0 (>= 0 with ``zero_ok``), else a LapsimError naming it."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise LapsimError(
            f"{track.name}: gates option {name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not (math.isfinite(out) and (out >= 0 if zero_ok else out > 0)):
        raise LapsimError(f"{track.name}: gates option {name} must be "
                          f"{'>=' if zero_ok else '>'} 0, got {value!r}")
    return out


def _check_options(track, gate_step, starts, max_iter, tol, step_tol, max_time, direction,
                   distinct_tol, smoothing, workers) -> _Options:
    gate_step = DEFAULT_GATE_STEP[track.kind] if gate_step is None else _number(
        track, "gate_step", gate_step)
    if isinstance(starts, str):
        starts = tuple(s.strip() for s in starts.split(",") if s.strip())
    starts = tuple(starts)
    bad = [s for s in starts if s not in STARTS]
    if bad or not starts:
        raise LapsimError(f"{track.name}: gates option starts must name some of "
                          f"{', '.join(STARTS)}, got {starts!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise LapsimError(
            f"{track.name}: gates option max_iter must be an integer >= 0, got {max_iter!r}")
    if direction not in ("lbfgs", "gradient"):
        raise LapsimError(f"{track.name}: gates option direction must be 'lbfgs' or 'gradient', "
                          f"got {direction!r}")
    starts = tuple(dict.fromkeys(starts))
    if workers is None:
        workers = min(len(starts), os.cpu_count() or 1)
    elif isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise LapsimError(f"{track.name}: gates option workers must be an integer >= 1 "
                          f"(1 = one start after the other), got {workers!r}")
    return _Options(
        gate_step, starts, int(max_iter), _number(track, "tol", tol),
        _number(track, "step_tol", step_tol),
        None if max_time is None else _number(track, "max_time", max_time), direction,
        _number(track, "distinct_tol", distinct_tol),
        (SMOOTHING_GATES * gate_step if smoothing is None
         else _number(track, "smoothing", smoothing, zero_ok=True)),
        SECTOR_GATES, min(int(workers), len(starts)),
    )
