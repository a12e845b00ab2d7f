"""The ``gates`` options (:class:`~lapsim.optimize.options.GatesOptions`, checked when made)
resolved for one track: the defaults that depend on it filled in."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

from lapsim.optimize.options import STARTS, Direction, GatesOptions

if TYPE_CHECKING:
    from lapsim.track.track import Track

__all__ = ["DEFAULT_GATE_STEP", "SECTOR_GATES", "SMOOTHING_GATES", "STARTS", "resolve"]

#: Default spacing of the design gates by track kind. [m]
DEFAULT_GATE_STEP = {"circuit": 10.0, "fs": 2.0}
#: Design gates per sector for the sector steps (:func:`.descent._sector_steps`).
SECTOR_GATES = 16
#: Default smoothing length of the descent metric, in design-gate spacings. [-]
SMOOTHING_GATES = 2.0


@dataclass(frozen=True, slots=True)
class _Options:
    """:class:`GatesOptions` on one track, every default resolved."""

    gate_step: float  # [m]
    starts: tuple[str, ...]
    max_iter: int
    tol: float  # [-]
    step_tol: float  # [-]
    max_time: float | None  # [s]
    direction: Direction
    distinct_tol: float  # [m]
    smoothing: float  # [m]
    sector: int
    workers: int


def resolve(track: Track, options: GatesOptions) -> _Options:
    """``options`` on ``track``: the design-gate spacing of its kind, the smoothing length
    from it, the workers from the starts and the cores (at most one per start)."""
    gate_step = DEFAULT_GATE_STEP[track.kind] if options.gate_step is None else options.gate_step
    starts = tuple(options.starts)
    workers = min(len(starts), os.cpu_count() or 1) if options.workers is None else options.workers
    return _Options(
        gate_step,
        starts,
        options.max_iter,
        options.tol,
        options.step_tol,
        options.max_time,
        options.direction,
        options.distinct_tol,
        SMOOTHING_GATES * gate_step if options.smoothing is None else options.smoothing,
        SECTOR_GATES,
        min(workers, len(starts)),
    )
