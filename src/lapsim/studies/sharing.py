"""Schedules shared over the cars a study compares, in rounds until no lap improves.

The cars of a study are the nodes of a graph whose edges join the cars compared with each
other (:func:`grid_neighbours`, :func:`nearest_neighbours`, or a sensitivity table's rows).
Each car starts on its own lap (its own schedule, :mod:`lapsim.studies.schedules`), and every
car is *pending*: its winning schedule is still to be handed on. In each round the fastest
pending cars (:data:`BATCH_SHARE` of them, at least :data:`MIN_BATCH`) hand their winners on:
each of their neighbours that laps slower is driven on it, unless it has driven that schedule
already or it is its own winner, and a strictly faster lap makes that schedule the
neighbour's winner (and the neighbour pending). The rounds end when no car is pending.

Then, of two neighbours, the slower has been driven on the faster's final winning schedule
(it was handed on when it last changed, and a car's lap only ever gets faster). If the slower
were the more capable car it would lap that schedule no slower than the faster car does (the
lap on a fixed schedule is monotone in capability): so the more capable of two neighbours is
never the slower (to the lap simulation's rounding, 1 ms). A faster car need not be driven on
a slower neighbour's schedule for this, and is not (``mode="all"`` does it, for the library).

Handing on the fastest cars' winners first is a label-correcting search, as in a shortest-path
problem: a good schedule spreads before the poorer ones it would replace, so that few cars
are driven on a schedule that a better one then replaces. Measured on a 40 x 25 grid on Monza
(the STI, tyre pressure x mass, ``benchmarks/bench_sweep.py``): 2.8 laps a point, where
handing on every pending car's winner each round takes 6.5 (and ``mode="all"`` more still),
for the same laps to 0.1 ms on average.

A round's work is fixed by the state before it, so its outcome does not depend on the order in
which its laps end (threads, a Dask cluster), and a study stopped between two rounds continues
from the winners and the pending cars of the last whole round to the same end. A winning
schedule is always some car's own: the winners are kept as the index of that car.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from lapsim.studies.schedules import Drive, Schedule

#: The share of the pending cars, the fastest first, that hand their winners on in a round
#: (see the module's text: measured on a 1000-point Monza grid, 2.8 laps a point; all of them
#: at once, 6.5).
BATCH_SHARE = 0.05
#: ... and at least this many.
MIN_BATCH = 8
#: Which neighbours' schedules a car is driven on (:class:`Sharing`'s ``mode``): those of the
#: neighbours that lap faster than it (the default), or of every neighbour.
FASTER, ALL = "faster", "all"
MODES = (FASTER, ALL)
#: What a study's ``schedules`` option takes: a mode, or each car on its own schedule only.
CHOICES = (FASTER, ALL, "own")


def check_mode(schedules: str) -> None:
    """``schedules`` is one of :data:`CHOICES`; else a ConfigError saying what is."""
    if schedules not in CHOICES:
        from lapsim.errors import ConfigError

        raise ConfigError(f"schedules {schedules!r}: expected one of {', '.join(CHOICES)}")


class Work(NamedTuple):
    """What a round asks of one car: the cars whose own schedules it is to be driven on."""

    node: int
    origins: tuple[int, ...]


class Round(NamedTuple):
    """One round: the cars whose winning schedules it hands on (``batch``), and the work
    that makes for their neighbours."""

    batch: tuple[int, ...]
    work: list[Work]


class Found(NamedTuple):
    """What a round found for one car: its fastest lap on the schedules of :class:`Work`
    (origin -1 and no drive where none was faster than its winner)."""

    node: int
    origin: int
    drive: Drive | None
    laps: int
    refused: int


def try_origins(laps, car, work: Work, schedules, best: float, packed=None) -> Found:
    """Drive ``car`` on the schedules of ``work.origins`` (in order; ``schedules[k]`` is car
    ``k``'s); the first strictly fastest below ``best`` [s] wins. ``packed``: the car
    packed, where the caller keeps it."""
    origin, found, refused = -1, None, 0
    for k in work.origins:
        schedule = schedules[k]
        assert schedule is not None
        d = laps.on(car, schedule, packed)
        if d is None:
            refused += 1
        elif d.lap_time < best:
            origin, found, best = k, d, d.lap_time
    return Found(work.node, origin, found, len(work.origins), refused)


class Sharing:
    """The state of the rounds: each car's winning schedule (the index of the car whose own
    it is) and lap, and the cars whose winner is still to be handed on (``pending``).

    Parameters
    ----------
    schedules : sequence of Schedule or None
        Each car's own schedule (None for a car without a lap: a failed point).
    drives : sequence of Drive or None
        Each car's best lap so far (its own at the start).
    neighbours : sequence of sequence of int
        The cars each car is compared with (made symmetric here).
    winners : sequence of int, optional
        Each car's winner so far (default: its own), for a study taken up again.
    pending : collection of int, optional
        The cars whose winner is still to be handed on (default: all, as before round 1).
    rounds : int
        Rounds run so far.
    mode : {"faster", "all"}
        ``"faster"`` (default): a car is driven on a neighbour's schedule when that neighbour
        laps faster than it; ``"all"``: on every neighbour's. See the module's text.
    """

    def __init__(
        self,
        schedules: Sequence[Schedule | None],
        drives: Sequence[Drive | None],
        neighbours: Sequence[Sequence[int]],
        winners: Sequence[int] | None = None,
        pending: Sequence[int] | None = None,
        rounds: int = 0,
        mode: str = FASTER,
    ):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.mode = mode
        n = len(schedules)
        self.schedules = list(schedules)
        self.drives = list(drives)
        self.alive = [
            s is not None and d is not None for s, d in zip(schedules, drives, strict=True)
        ]
        links: list[set[int]] = [set() for _ in range(n)]
        for i, near in enumerate(neighbours):
            for j in near:
                if j != i and self.alive[i] and self.alive[j]:
                    links[i].add(int(j))
                    links[int(j)].add(i)
        self.neighbours = [sorted(s) for s in links]
        self.canon = _canonical(self.schedules)
        self.winners = [i if self.alive[i] else -1 for i in range(n)]
        if winners is not None:
            self.winners = [int(w) if self.alive[i] else -1 for i, w in enumerate(winners)]
        every = range(n) if pending is None else (int(i) for i in pending)
        self.pending = {i for i in every if self.alive[i]}
        self.rounds = rounds
        self.tried: list[set[int]] = [{self.canon[i]} if self.alive[i] else set() for i in range(n)]
        self.laps = 0  # laps run by the rounds (the own laps not counted)
        self.refused = 0

    def next_round(self) -> Round:
        """The next round (none left when :attr:`pending` is empty): the fastest share
        :data:`BATCH_SHARE` of the pending cars (at least :data:`MIN_BATCH`) hand their
        winners on; a neighbour is driven on each (if it laps slower, with ``"faster"``)
        unless it has driven it already or it is its own winner."""
        order = sorted(self.pending, key=lambda i: (self.best(i), i))
        batch = order[: max(MIN_BATCH, math.ceil(BATCH_SHARE * len(order)))]
        wanted: dict[int, set[int]] = {}
        for j in batch:
            schedule, t_j = self.canon[self.winners[j]], self.best(j)
            for i in self.neighbours[j]:
                if self.mode == ALL or t_j < self.best(i):
                    wanted.setdefault(i, set()).add(schedule)
        work = []
        for i in sorted(wanted):
            origins = wanted[i] - self.tried[i] - {self.canon[self.winners[i]]}
            if origins:
                work.append(Work(i, tuple(sorted(origins))))
        return Round(tuple(batch), work)

    def apply(self, done: Round, found: Sequence[Found]) -> list[int]:
        """Take in a whole round's results; returns the cars whose winner changed (they are
        pending now, the batch no longer)."""
        by_node = {f.node: f for f in found}
        changed = []
        for w in done.work:
            f = by_node[w.node]
            self.tried[w.node].update(w.origins)
            self.laps += f.laps
            self.refused += f.refused
            if f.origin >= 0 and f.drive is not None:
                self.winners[w.node] = f.origin
                self.drives[w.node] = f.drive
                changed.append(w.node)
        self.pending.difference_update(done.batch)
        self.pending.update(changed)
        self.rounds += 1
        return changed

    def drive(self, node: int) -> Drive:
        """The fastest lap of a car that has one."""
        d = self.drives[node]
        if d is None:
            raise ValueError(f"car {node} has no lap")
        return d

    def best(self, node: int) -> float:
        d = self.drives[node]
        return d.lap_time if d is not None else math.inf


def _canonical(schedules: Sequence[Schedule | None]) -> list[int]:
    """For each schedule, the first one driving the same (equal gears on the same line)."""
    first: dict[tuple[int, bytes], int] = {}
    out = []
    for i, s in enumerate(schedules):
        if s is None:
            out.append(-1)
            continue
        key = (id(s.path), np.asarray(s.gears, dtype=np.int8).tobytes())
        out.append(first.setdefault(key, i))
    return out


def grid_neighbours(shape: Sequence[int]) -> list[list[int]]:
    """The neighbours of each point of a grid (C order, as :func:`lapsim.studies.sweep.plan`
    makes it): one step either way along each axis."""
    n = int(np.prod(shape))
    index = np.arange(n).reshape(tuple(shape))
    out: list[list[int]] = [[] for _ in range(n)]
    for axis in range(len(shape)):
        a = np.moveaxis(index, axis, 0)
        for lo, hi in zip(a[:-1].ravel(), a[1:].ravel(), strict=True):
            out[int(lo)].append(int(hi))
            out[int(hi)].append(int(lo))
    return out


def nearest_neighbours(points: np.ndarray, count: int) -> list[list[int]]:
    """The ``count`` nearest points of each point (in coordinates scaled to the points'
    range on each axis); with :class:`Sharing` the relation is made symmetric."""
    from scipy.spatial import cKDTree

    x = np.asarray(points, dtype=float)
    if len(x) < 2:
        return [[] for _ in range(len(x))]
    span = np.ptp(x, axis=0)
    scaled = (x - x.min(axis=0)) / np.where(span > 0.0, span, 1.0)
    k = min(count + 1, len(x))
    _, idx = cKDTree(scaled).query(scaled, k=k)
    return [[int(j) for j in row if j != i][:count] for i, row in enumerate(np.atleast_2d(idx))]


__all__ = [
    "ALL",
    "CHOICES",
    "FASTER",
    "MODES",
    "Found",
    "Round",
    "Sharing",
    "Work",
    "check_mode",
    "grid_neighbours",
    "nearest_neighbours",
    "try_origins",
]
