"""``gates``: the racing line as one lambda per gate, the lap simulation as the objective.

The design variables are the lambdas of a subset of the track's gates, about one per
``gate_step`` (default 10 m on a circuit, 2 m on a Formula Student course). The line is the
cubic spline through those gate points with its knots fixed at the start line, sampled at about
the track's step for the lap simulation (see :mod:`lapsim.optimize.gates_gradient`). Why
coarse gates: the spline through them carries every line worth driving, the problem has a few
hundred variables instead of thousands, and the lap time on the sampled spline agrees with the
lap time on :meth:`Track.line` through the same line to about 0.1 %; with a design gate at every
station (0.5 m on fsg) the optimizer found worse lines and the curvature at the samples
depended visibly on the fixed knots.

Method
------
Projected descent with an Armijo backtracking line search (Bertsekas, "Nonlinear Programming",
2nd ed., 1999, sec. 2.3): from ``lam`` the trial ``P(lam + t d)`` is accepted when
``T(trial) <= T(lam) + c g . (trial - lam)`` (``c`` = :data:`ARMIJO`), else ``t`` is halved. The
projection ``P`` clips to :func:`~lapsim.optimize.common.lambda_limits` at the design gates and
then pushes the design gates around any *station* whose lambda (linearized) leaves its bounds
back in, so the line is inside the bounds at every gate of the track, not only at the design
gates (clipping the stations afterwards would leave kinks that cost tenths of a second).

The direction: plain steepest descent in lambda (or in metres) fails here. The lap time reacts
to the curvature, i.e. to second differences of the lateral offset, so the raw gradient is a
zig-zag and a step of a millimetre along it already loses time (measured: fsg stalls at
22.97 s against 19.5 s). The gradient is therefore taken in a Sobolev metric
``M = I + l^4 D2' D2`` on the lateral offset in metres (``D2`` the second difference between
design gates, ``l`` = ``smoothing``, default two gate spacings; one sparse factorization per
start), and, by default (``direction="lbfgs"``), turned into the limited-memory BFGS direction
with ``M^-1`` as the initial inverse Hessian (Nocedal and Wright, "Numerical Optimization",
2nd ed., 2006, alg. 7.4) on the gates not held at a bound. ``direction="gradient"`` is the
preconditioned steepest descent alone. The first trial moves the gate that moves most by four
times the last accepted move (at most :data:`MAX_MOVE`).

The lap time is only piecewise smooth: the gear choice, the shift timing and which limit binds
switch discretely, and one switched shift moves the lap time by up to the shift time (0.25 s
for the FS car, measured on fsg: a millimetre moved the car into an extra up-shift). The
gradient (adjoint of the simulation with those decisions frozen) is exact between switches; the
line search only accepts real decreases, so a switch can stop progress but never reverse it.
The optimizer walks into such switches, and once there every full step is blocked by the one
place where it sits. Then the step is retried with the gradient of one half of the track, and
of the halves of a half that gains nothing, down to :data:`SECTOR_GATES` gates; the smallest
parts that still gain nothing are *held* (like gates at a bound) for the following iterations.
When no step gains, the held gates are released once more; when still nothing gains, the start
ends, and the status says why (:func:`_no_step_gains`). The smallest trial step of the line
search along the projected, scaled gradient (the gate moving most moves by ``step_tol`` to twice
that in lambda) is taken as the test: when it gains at most ``tol`` of the lap time even to
first order (or loses, the bounds pushing it back), the gradient is small and the start has
"converged"; when the gradient promises more there, the lap time jumps at a discrete switch and
the start has "stalled" (not a convergence: its message gives the promised and the actual change
of that step and where the gear choice or a shift switches; measured on fsg, a step of 1e-4 in
lambda that should gain 1.4 ms costs 0.22 s). A start also converges when the relative gain
stays <= ``tol`` for :data:`PATIENCE` iterations (its message gives what the gradient still
promises), and stops at ``max_iter`` iterations or at the ``max_time`` budget
("max_iterations").

Every :data:`CHECK_EVERY` iterations, and at the end, the line is also simulated as it is
returned (``track.line`` through the lambdas where the spline crosses every gate): this
resampled line can switch a shift the sampled spline did not, so the line returned for a start
is the checked iterate with the lowest lap time as returned (``extra["returned_iteration"]``);
``history`` is the objective per iteration (non-increasing).

Multi-start
-----------
Different start lines end in different local minima. The starts are ``"centre"`` (the track's
reference line), ``"inside"`` and ``"outside"`` (the reference line pulled towards the inside,
or the outside, of every corner by the sign of the track's curvature smoothed over three track
widths, fully for a radius of five widths or less) and ``"mincurv"`` (the minimum-curvature line
of :func:`lapsim.optimize.qp.mincurv`, skipped with a log message if it fails). Two minima are
the same when their lines are nowhere more than ``distinct_tol`` (0.5 m) apart laterally, at
every gate of the track; ``extra["local_minima"]`` lists every start's minimum, fastest first,
with ``distinct`` true for the first of each group and ``same_as`` naming it for the others. The
fastest is returned.

The starts run in ``workers`` threads (default one per start, at most one per CPU): the lap
simulation and the adjoint are numba functions compiled ``nogil``, and the sparse products and
large numpy operations release the GIL too, so the starts run side by side (measured on Monza
with the formula car on 2 cores: each start takes 4-13 % longer than alone, and the four starts
take 45 s instead of 71 s; the longest pair of starts on one thread sets the time). Each start
computes everything it uses (its start line, spline, metric and counters), so the result does
not depend on the number of workers. A stop flag shared by the starts is checked before every
lap simulation: Ctrl-C (KeyboardInterrupt in the calling thread), a progress callback that
raises KeyboardInterrupt or an error in one start sets it, every start then returns its last
accepted iterate within about one lap simulation, and the result is "interrupted" (the error is
raised). The progress callback is called from the worker threads, one call at a time.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import threading
import time
from collections.abc import Callable
from concurrent import futures
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as splinalg

from lapsim import interrupt
from lapsim.errors import LapsimError
from lapsim.optimize import gates_gradient as gg
from lapsim.optimize.common import lambda_limits, make_result, offset_to_lambda
from lapsim.optimize.result import SUCCESSFUL

if TYPE_CHECKING:
    from lapsim.optimize.result import LineResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

_log = logging.getLogger(__name__)

Progress = Callable[[dict[str, Any]], None]

STARTS = ("centre", "inside", "outside", "mincurv")
#: Default spacing of the design gates by track kind. [m]
DEFAULT_GATE_STEP = {"circuit": 10.0, "fs": 2.0}
#: Iterations in a row with a relative gain below ``tol`` before a start counts as converged.
PATIENCE = 5
ARMIJO = 1e-4  # [-] sufficient-decrease constant c
MEMORY = 8  # L-BFGS pairs kept
MAX_MOVE = 1.0  # [m] the largest lateral move of any gate in a first trial step
MAX_HALVINGS = 40
#: Design gates per sector for the sector steps (see :func:`_sector_steps`).
SECTOR_GATES = 16
#: Every this many iterations the line is also simulated as returned (``track.line``).
CHECK_EVERY = 5
#: A station outside its bounds pushes the design gates that carry at least this share of it.
STATION_PUSH_SHARE = 0.2
#: Default smoothing length of the descent metric, in design-gate spacings. [-]
SMOOTHING_GATES = 2.0


@dataclass(slots=True)
class _Run:
    """One start's descent: the best lambdas at the design gates and how it went."""

    start: str
    lam: np.ndarray
    lap_time: float  # [s] on the sampled spline
    start_lap_time: float  # [s]
    history: list = field(default_factory=list)
    iterations: int = 0
    status: str = "max_iterations"
    message: str = ""
    line_lap_time: float = math.inf  # [s] best lap time on track.line of the checked iterates
    line_lam: np.ndarray | None = None  # its lambdas at every station
    line_iteration: int = -1
    evaluations: int = 0  # lap simulations on the sampled spline, with or without gradient
    gradients: int = 0  # of which with the gradient
    solve_time: float = 0.0  # [s] wall-clock time of the start, its start line included

    def check(self, problem: _Problem, lam, iteration: int) -> None:
        """Simulate ``track.line`` through ``lam`` and keep it if it is the fastest so far."""
        full = problem.station_lambda(lam)
        lap = problem.line_lap_time(full)
        if lap < self.line_lap_time:
            self.line_lap_time, self.line_lam, self.line_iteration = lap, full, iteration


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


def design_gates(track: Track, gate_step: float) -> np.ndarray:
    """Station indices of about one design gate per ``gate_step`` [m] (open: both ends).

    >>> from lapsim.io.track_catalog import load_track
    >>> track = load_track("fsg")          # 309 m, a station every 0.5 m
    >>> len(track), len(design_gates(track, 2.0))
    (617, 154)
    """
    n = len(track)
    if track.closed:
        m = min(n, max(8, int(round(track.length / gate_step))))
        return np.unique(np.round(np.linspace(0, n, m, endpoint=False)).astype(np.int64))
    m = min(n, max(4, int(round(track.length / gate_step)) + 1))
    return np.unique(np.round(np.linspace(0, n - 1, m)).astype(np.int64))


def _smoothed(values: np.ndarray, half: int, closed: bool) -> np.ndarray:
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    if closed:
        ext = np.concatenate([values[-half:], values, values[:half]]) if half else values
        return np.convolve(ext, kernel, mode="valid")
    return np.convolve(np.pad(values, half, mode="edge"), kernel, mode="valid")


def start_lines(track: Track, vehicle: Vehicle, names, lo, hi, margin) -> dict[str, np.ndarray]:
    """Lambda at every gate for each named start line (see the module docstring). [-]"""
    centre = np.clip(offset_to_lambda(track, np.zeros(len(track))), lo, hi)
    width = float(np.mean(track.width))
    spacing = track.length / len(track)
    kappa = _smoothed(track.curvature, max(1, int(round(3.0 * width / spacing))), track.closed)
    bias = np.clip(kappa * 5.0 * width, -1.0, 1.0)  # +1: a left turn of radius <= 5 widths
    toward_left = np.where(bias > 0, bias * (lo - centre), -bias * (hi - centre))
    out = {}
    for name in names:
        if name == "centre":
            out[name] = centre
        elif name == "inside":
            out[name] = centre + toward_left
        elif name == "outside":
            out[name] = centre + np.where(bias > 0, bias * (hi - centre), -bias * (lo - centre))
        elif name == "mincurv":
            try:
                from lapsim.optimize.qp import mincurv
            except ImportError as exc:  # the QP methods are optional for this one
                _log.warning("gates: no mincurv start (%s)", exc)
                continue
            try:
                out[name] = np.clip(mincurv(track, vehicle, margin=margin).lam, lo, hi)
            except (LapsimError, ValueError, RuntimeError) as exc:  # one start less, not a failure
                _log.warning("gates: no mincurv start (%s)", exc)
    return {k: np.clip(v, lo, hi) for k, v in out.items()}


def _smoothing_metric(knots: np.ndarray, closed: bool, length: float):
    """Factorized ``M = I + length^4 D2' D2`` on the design gates, ``D2`` the second
    difference of the lateral offset over the knot spacing (a Sobolev metric: a wiggle of
    wavelength ``2 pi length`` costs about twice its plain size). [-]"""
    h = np.diff(knots)
    m = len(h) if closed else len(h) + 1
    rows = np.arange(m) if closed else np.arange(1, m - 1)
    hp = h[(rows - 1) % len(h)]
    hn = h[rows % len(h)] if closed else h[rows]
    mean = 0.5 * (hp + hn)
    cols = np.concatenate([(rows - 1) % m, rows, (rows + 1) % m])
    vals = np.concatenate([1.0 / (hp * mean), -(1.0 / hp + 1.0 / hn) / mean, 1.0 / (hn * mean)])
    d2 = sparse.csr_matrix((vals, (np.tile(np.arange(len(rows)), 3), cols)), shape=(len(rows), m))
    metric = sparse.identity(m, format="csc") + length**4 * (d2.T @ d2).tocsc()
    return splinalg.factorized(metric.tocsc())


class _Stopped(Exception):
    """The shared stop flag is set: Ctrl-C, a progress callback that raised
    KeyboardInterrupt, or an error in another start."""


class _StopFlag:
    """A stop flag shared by the starts, with the reason of whoever set it first."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self._lock = threading.Lock()
        self.reason = ""

    def set(self, reason: str) -> None:
        with self._lock:
            if not self._event.is_set():
                self.reason = reason
                self._event.set()

    def is_set(self) -> bool:
        if not self._event.is_set() and interrupt.requested():  # SIGINT/SIGTERM
            self.set(interrupt.reason())
        return self._event.is_set()


class _Problem:
    """The lap time on the spline through the design gates, its bounds and counters.

    ``stop`` (a :class:`_StopFlag`) is checked before every lap simulation of the descent:
    once it is set, :meth:`value` and :meth:`value_grad` raise :class:`_Stopped`.
    """

    def __init__(self, track, vehicle, pv, gates, lam_start, lo_full, hi_full, smoothing,
                 stop: _StopFlag | None = None):
        self.track, self.vehicle = track, vehicle
        self.stop = stop
        self.spline = gg.build_spline(track, gates, lam_start)
        self.pv = pv
        self.lo, self.hi = lo_full[gates], hi_full[gates]
        self.lo_full, self.hi_full = lo_full, hi_full
        self.width = track.width[gates]
        self._solve = _smoothing_metric(self.spline.knots, track.closed, smoothing)
        self._stations: tuple[Any, ...] | None = None  # (c, A, valid, rows, cols, share)
        self._tau = None
        self.last_move = MAX_MOVE  # [m] largest gate move of the last accepted step
        self.evaluations = 0
        self.gradients = 0

    def refresh(self, lam) -> None:
        """Linearize the lambda of every station between the design gates at ``lam``."""
        if len(self.spline.gates) == len(self.track):
            return
        c, a, self._tau = gg.station_map(self.track, self.spline, lam, self._tau)
        a = a.tocoo()
        strong = a.data >= STATION_PUSH_SHARE * np.maximum(a.data.max(initial=0.0), 1e-300)
        rows, cols, vals = a.row[strong], a.col[strong], a.data[strong]
        valid = np.zeros(len(c), dtype=bool)
        valid[a.row] = True
        share = np.bincount(rows, vals, minlength=len(c))
        self._stations = (c, a.tocsr(), valid, rows, cols, np.where(share > 0, share, 1.0))

    def project(self, lam) -> np.ndarray:
        """Clip to the bounds at the design gates, then push the two design gates around any
        station whose lambda (linearized) leaves its bounds inwards until none does. [-]"""
        lam = np.clip(lam, self.lo, self.hi)
        if self._stations is None:
            return lam
        c, a, valid, rows, cols, share = self._stations
        lo_st, hi_st = self.lo_full, self.hi_full
        for _ in range(12):
            mu = c + a @ lam
            under = np.where(valid, lo_st - mu, 0.0)
            over = np.where(valid, mu - hi_st, 0.0)
            if max(under.max(), over.max()) <= 1e-7:
                break
            up = np.zeros(len(lam))
            down = np.zeros(len(lam))
            np.maximum.at(up, cols, np.maximum(under[rows], 0.0) / share[rows])
            np.maximum.at(down, cols, np.maximum(over[rows], 0.0) / share[rows])
            lam = np.clip(lam + up - down, self.lo, self.hi)
        return lam

    def station_lambda(self, lam) -> np.ndarray:
        """Lambda at every station of the line through ``lam``, within the bounds. [-]"""
        full = gg.station_lambda(self.track, self.spline, lam, self._tau)
        return np.clip(full, self.lo_full, self.hi_full)

    def line_lap_time(self, full) -> float:
        """Lap time on ``track.line(full)``, the line as it is returned. [s]"""
        from lapsim.simulate.lap import simulate_lap

        return float(simulate_lap(self.track.line(full), self.vehicle).lap_time)

    def precondition(self, g: np.ndarray, free: np.ndarray) -> np.ndarray:
        """``W^-1 M^-1 W^-1 g`` on the free gates (W = gate width: metres of offset). [-]"""
        out = self._solve(np.where(free, g, 0.0) / self.width) / self.width
        return np.where(free, out, 0.0)

    def _check_stop(self) -> None:
        if self.stop is not None and self.stop.is_set():
            raise _Stopped

    def value(self, lam):
        """Lap time on the sampled spline through ``lam``; inf if the car stalls. [s]"""
        self._check_stop()
        self.evaluations += 1
        return gg.lap_time(self.spline, self.pv, lam)

    def value_grad(self, lam):
        """Lap time [s] and its gradient in the design lambdas [s]."""
        self._check_stop()
        self.gradients += 1
        t, g, _ = gg.lap_time_gradient(self.spline, self.pv, lam)
        return t, g

    def decisions(self, lam):
        """The simulation on the sampled spline through ``lam`` with its discrete decisions
        (not interrupted by the stop flag): ``(time step per sample [s], gear, shift
        direction, distance along the line of every sample [m])``."""
        self.evaluations += 1
        geom = gg.line_geometry(self.spline, lam)
        out = gg.simulate_geometry(self.pv, geom)
        distance = np.concatenate([[0.0], np.cumsum(geom.segment_length)[:-1]])
        return out[11], out[3], out[8], distance


def _lbfgs(g, pairs, free, precondition):
    """L-BFGS two-loop direction ``-H g`` on the free gates, ``H0 = gamma * precondition``."""
    q = np.where(free, g, 0.0)
    alphas = []
    for s, y, rho in reversed(pairs):
        a = rho * np.dot(s, q)
        alphas.append(a)
        q = q - a * y
    if pairs:
        s, y, _ = pairs[-1]
        ys = np.dot(y, precondition(y, free))
        gamma = np.dot(s, y) / ys if ys > 0 else 1.0
    else:
        gamma = 1.0
    r = gamma * precondition(q, free)
    for (s, y, rho), a in zip(pairs, reversed(alphas), strict=True):
        b = rho * np.dot(y, r)
        r = r + s * (a - b)
    return -np.where(free, r, 0.0)


def _line_search(problem: _Problem, lam, value, grad, d, t, step_tol):
    """Armijo backtracking along the projected path ``clip(lam + t d)``, halving ``t``;
    returns ``(trial, lap time)`` or None when the step falls below ``step_tol``."""
    for _ in range(MAX_HALVINGS):
        trial = problem.project(lam + t * d)
        step = trial - lam
        if np.max(np.abs(step)) < step_tol:
            return None
        t_value = problem.value(trial)
        if t_value <= value + ARMIJO * np.dot(grad, step):
            problem.last_move = float(np.max(np.abs(step) * problem.width))
            return trial, t_value
        t *= 0.5
    return None


def _first_step(problem: _Problem, d) -> float:
    """Step length of the first trial: the gate moving most moves four times as far as in the
    last accepted step, at most :data:`MAX_MOVE` metres."""
    move = np.max(np.abs(d) * problem.width)
    return min(MAX_MOVE, 4.0 * problem.last_move) / move if move > 0.0 else 0.0


def _sector_steps(problem: _Problem, lam, value, grad, free, sector, step_tol):
    """When the whole step is blocked (typically by a discrete switch of the simulation,
    e.g. a gear shift, in one place), step with the gradient of part of the track only:
    each half of the free design gates, and the halves of a half that gains nothing, down to
    ``sector`` gates (so one blocking switch costs about 2 log2(m / sector) line searches).

    Returns ``(lam, lap time, gained, blocked)``: ``blocked`` marks the gates of the smallest
    parts that gained nothing (where a switch sits).
    """
    gained = False
    blocked = np.zeros(len(lam), dtype=bool)
    mid = len(lam) // 2
    todo = [(mid, len(lam)), (0, mid)]
    while todo:
        first, stop = todo.pop()
        mask = np.zeros(len(lam), dtype=bool)
        mask[first:stop] = True
        mask &= free
        if not mask.any():
            continue
        d = -problem.precondition(grad, mask)
        t = _first_step(problem, d)
        found = None if t == 0.0 else _line_search(problem, lam, value, grad, d, t, step_tol)
        if found is not None:
            (lam, value), gained = found, True
        elif stop - first > sector:
            mid = (first + stop) // 2
            todo += [(mid, stop), (first, mid)]
        else:
            blocked[first:stop] = True
    return lam, value, gained, blocked


def _step(problem: _Problem, lam, value, grad, free, pairs, opts):
    """One iteration's step: L-BFGS, else the scaled gradient, on the ``free`` gates; returns
    ``(lam, lap time, how)`` or None when neither gains."""
    if opts.direction == "lbfgs" and pairs:
        d = _lbfgs(grad, pairs, free, problem.precondition)
        if np.dot(d, grad) < 0.0:
            found = _line_search(problem, lam, value, grad, d,
                                 min(1.0, _first_step(problem, d)), opts.step_tol)
            if found is not None:
                return (*found, "lbfgs")
        pairs.clear()  # the quasi-Newton step failed: fall back on the gradient
    d = -problem.precondition(grad, free)
    t = _first_step(problem, d)
    found = None if t == 0.0 else _line_search(problem, lam, value, grad, d, t, opts.step_tol)
    return None if found is None else (*found, "gradient")


def _at_bound(problem: _Problem, lam, grad) -> np.ndarray:
    """Design gates held at a bound by a gradient that points out of it."""
    lo, hi = problem.lo, problem.hi
    return ((lam <= lo + 1e-12) & (grad > 0)) | ((lam >= hi - 1e-12) & (grad < 0))


def _smallest_trial(problem: _Problem, lam, grad, step_tol):
    """The smallest trial of a line search along the scaled projected gradient (the last
    one before the step falls below ``step_tol``) and what it gains to first order. [-], [s]"""
    d = -problem.precondition(grad, ~_at_bound(problem, lam, grad))
    t = _first_step(problem, d)
    if t == 0.0:
        return lam.copy(), 0.0
    trial = problem.project(lam + t * d)
    for _ in range(MAX_HALVINGS):
        smaller = problem.project(lam + 0.5 * t * d)
        if np.max(np.abs(smaller - lam)) < step_tol:
            break
        t, trial = 0.5 * t, smaller
    return trial, float(-np.dot(grad, trial - lam))


def _first_order(promised: float) -> str:
    """What the smallest trial step would gain to first order, in words."""
    if promised > 0.0:
        return f"would gain {promised:.2g} s to first order"
    return f"would lose {-promised:.2g} s to first order, pushed back inside the bounds"


def _blocking_switch(problem: _Problem, lam, trial, promised) -> str:
    """Why the step from ``lam`` to ``trial`` gains nothing though the gradient promises
    ``promised`` [s]: its actual change of the lap time, and where the gear choice or a shift
    switches along the line (the switch whose stretch, up to the next switch, changes the
    lap time most)."""
    dt0, gear0, shift0, distance = problem.decisions(lam)
    dt1, gear1, shift1, _ = problem.decisions(trial)
    text = (f"the smallest trial step ({np.max(np.abs(trial - lam)):.2g} in lambda) should gain "
            f"{promised:.2g} s and changes the lap time by {np.sum(dt1) - np.sum(dt0):+.2g} s")
    changed = np.flatnonzero((gear0 != gear1) | (shift0 != shift1))
    if not len(changed):
        return text + ", with no gear or shift switching (the lap time is not smooth there)"
    firsts = changed[np.concatenate([[True], np.diff(changed) > 1])]
    ends = np.append(firsts[1:], len(dt0))
    jumps = np.array([np.sum(dt1[a:b] - dt0[a:b]) for a, b in zip(firsts, ends, strict=True)])
    jumps[-1] += np.sum(dt1[:firsts[0]] - dt0[:firsts[0]])
    k = int(np.argmax(np.abs(jumps)))
    where = f"at s = {distance[firsts[k]]:.0f} m of the line ({jumps[k]:+.2g} s up to the next)"
    if len(firsts) > 1:
        where = f"in {len(firsts)} places, most {where}"
    return text + f": the gear choice or a shift switches {where}"


def _no_step_gains(problem: _Problem, lam, value, grad, opts: _Options) -> tuple[str, str]:
    """Status and message when no step gains. "converged" when the gradient promises no gain
    worth having for the smallest trial step (pushed inside the bounds, it gains at most
    ``tol`` of the lap time to first order, or loses); else "stalled": the gradient promises
    a gain there but the lap time jumps, at a discrete switch of the simulation."""
    trial, promised = _smallest_trial(problem, lam, grad, opts.step_tol)
    if promised <= 0.0:
        return "converged", (
            f"the bounds block the gradient: the smallest trial step along it "
            f"{_first_order(promised)}, and no step gains")
    if promised <= opts.tol * value:
        return "converged", (
            f"projected gradient small: the smallest trial step along it {_first_order(promised)} "
            f"(<= tol x lap time), and no step gains")
    return "stalled", (
        f"stalled: no step along the gradient gains, down to the smallest ({opts.step_tol:g} in "
        f"lambda); " + _blocking_switch(problem, lam, trial, promised))


def _descend(problem: _Problem, run: _Run, opts: _Options, progress, deadline) -> _Run:
    """Projected L-BFGS / steepest descent with Armijo backtracking from ``run.lam``.

    Gates where a discrete switch of the simulation blocked every step (see
    :func:`_sector_steps`) are held, like gates at a bound, until no other step gains; then
    they are released once more before the start ends, "converged" or "stalled" (see
    :func:`_no_step_gains`). ``run`` holds the last accepted iterate at any time, so that a
    :class:`_Stopped` raised by a lap evaluation leaves it consistent.
    """
    lo, hi = problem.lo, problem.hi
    problem.refresh(np.clip(run.lam, lo, hi))
    lam = problem.project(run.lam)
    value, grad = problem.value_grad(lam)
    run.lam, run.lap_time, run.start_lap_time = lam, value, value
    run.history = [value]
    if not math.isfinite(value):
        run.status, run.message = "solver_failed", "the car stalls on the start line"
        return run
    run.check(problem, lam, 0)
    pairs: list = []
    quiet = 0
    held = np.zeros(len(lam), dtype=bool)
    for k in range(1, opts.max_iter + 1):
        if deadline is not None and time.perf_counter() > deadline:
            run.status, run.message = "max_iterations", "stopped at the time limit (max_time)"
            return run
        bound = _at_bound(problem, lam, grad)
        found = _step(problem, lam, value, grad, ~bound & ~held, pairs, opts)
        while found is None:
            trial, t_value, gained, blocked = _sector_steps(
                problem, lam, value, grad, ~bound & ~held, opts.sector, opts.step_tol)
            held |= blocked
            if gained:
                found = (trial, t_value, "sector steps")
            elif held.any():
                held[:] = False  # release the held gates once: has a switch moved?
                pairs.clear()
                found = _step(problem, lam, value, grad, ~bound, pairs, opts)
                if found is None:
                    trial, t_value, gained, _ = _sector_steps(
                        problem, lam, value, grad, ~bound, opts.sector, opts.step_tol)
                    found = (trial, t_value, "sector steps") if gained else False
            else:
                found = False
        if found is False:
            run.status, run.message = _no_step_gains(problem, lam, value, grad, opts)
            return run
        trial, _, how = found
        problem.refresh(trial)
        new_value, new_grad = problem.value_grad(trial)
        s, y = trial - lam, new_grad - grad
        sy = np.dot(s, y)
        if sy > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
            pairs.append((s, y, 1.0 / sy))
            del pairs[:-MEMORY]
        gain = (value - new_value) / value
        lam, value, grad = trial, new_value, new_grad
        run.lam, run.lap_time, run.iterations = lam, value, k
        run.history.append(value)
        if k % CHECK_EVERY == 0:
            run.check(problem, lam, k)
        if progress is not None:
            progress({"iteration": k, "lap_time": value, "start": run.start,
                      "message": f"start {run.start}, {how}"})
        quiet = quiet + 1 if gain <= opts.tol else 0
        if quiet >= PATIENCE:
            _, promised = _smallest_trial(problem, lam, grad, opts.step_tol)
            run.status = "converged"
            run.message = (f"relative gain <= {opts.tol:g} in {PATIENCE} iterations in a row "
                           f"(the smallest trial step along the projected gradient "
                           f"{_first_order(promised)})")
            return run
    run.status = "max_iterations" if opts.max_iter > 0 else "not_improved"
    run.message = f"stopped after max_iter = {opts.max_iter} iterations"
    return run


class _Reporter:
    """The progress callback, safe to call from the worker threads: one call at a time (a
    lock), each with the best lap time of all starts so far and how many are running.

    A KeyboardInterrupt raised by the callback propagates into the calling worker, which
    sets the stop flag (see :func:`_solve_start`).
    """

    def __init__(self, progress: Progress | None, total: int):
        self._progress = progress
        self._lock = threading.Lock()
        self._total = total
        self._running = 0
        self._done = 0
        self._best = math.inf

    def started(self) -> None:
        with self._lock:
            self._running += 1

    def finished(self) -> None:
        with self._lock:
            self._running -= 1
            self._done += 1

    def __call__(self, info: dict[str, Any]) -> None:
        if self._progress is None:
            return
        with self._lock:
            self._best = min(self._best, info["lap_time"])
            info = dict(info, best_lap_time=self._best, starts_running=self._running,
                        starts_done=self._done, starts_total=self._total)
            if self._total > 1:
                info["message"] += (f"; {self._running} of {self._total} starts running, "
                                    f"best {self._best:.3f} s")
            self._progress(info)


@dataclass(frozen=True, slots=True, eq=False)
class _Shared:
    """What every start reads and never changes, plus the stop flag and the reporter."""

    track: Any
    vehicle: Any
    pv: Any
    gates: np.ndarray
    lo_full: np.ndarray
    hi_full: np.ndarray
    margin: float | None
    opts: _Options
    deadline: float | None  # [s] on time.perf_counter
    stop: _StopFlag
    report: _Reporter


#: How often the calling thread wakes up while it waits for the starts: a Ctrl-C that the
#: operating system delivers to a worker thread is seen by the calling thread only then. [s]
POLL = 0.1


def _solve_start(name: str, shared: _Shared) -> _Run | None:
    """One start from its start line to its minimum (run in a worker thread).

    Everything a start computes is its own (its start line, spline, metric, counters), so its
    result does not depend on which thread runs it or on what the other starts do. Returns
    None when the start never began: stopped or out of time before it, or no start line
    (mincurv failed). An error stops the other starts before it propagates.
    """
    try:
        return _descend_from(name, shared)
    except BaseException as exc:
        shared.stop.set(f"{type(exc).__name__} in start {name}")
        raise


def _descend_from(name: str, sh: _Shared) -> _Run | None:
    """The body of :func:`_solve_start`."""
    began = time.perf_counter()
    if sh.stop.is_set() or (sh.deadline is not None and began > sh.deadline):
        return None
    lines = start_lines(sh.track, sh.vehicle, (name,), sh.lo_full, sh.hi_full, sh.margin)
    if name not in lines:
        return None
    lam_start = lines[name][sh.gates]
    problem = _Problem(sh.track, sh.vehicle, sh.pv, sh.gates, lam_start, sh.lo_full, sh.hi_full,
                       sh.opts.smoothing, stop=sh.stop)
    run = _Run(name, lam_start.copy(), math.inf, math.inf)
    sh.report.started()
    try:
        _descend(problem, run, sh.opts, sh.report, sh.deadline)
    except _Stopped:
        run.status, run.message = "interrupted", f"interrupted ({sh.stop.reason})"
    except KeyboardInterrupt:  # raised by the progress callback: stop every start
        sh.stop.set(f"KeyboardInterrupt in the progress callback, start {name}")
        run.status, run.message = "interrupted", f"interrupted ({sh.stop.reason})"
    finally:
        sh.report.finished()
    run.evaluations = problem.evaluations + problem.gradients
    run.gradients = problem.gradients
    if math.isfinite(run.lap_time) and run.line_iteration != run.iterations:
        run.check(problem, run.lam, run.iterations)  # the line as returned, at the last iterate
    run.solve_time = time.perf_counter() - began
    return run


class _AllDone:
    """Set once every job given to :meth:`watch` is done (by the jobs' done callbacks).

    The calling thread waits on this one event rather than with :func:`futures.wait`, which
    takes the lock of every future in turn: a KeyboardInterrupt between two of them would
    leave a lock held and the finishing start blocked on it.
    """

    def __init__(self, count: int):
        self._left = count
        self._lock = threading.Lock()
        self._event = threading.Event()
        if count == 0:
            self._event.set()

    def watch(self, job) -> None:
        job.add_done_callback(self._one_done)

    def _one_done(self, _job) -> None:
        with self._lock:
            self._left -= 1
            if self._left == 0:
                self._event.set()

    def wait(self, *, stop_requests: bool = True) -> None:
        """Until every job is done; Ctrl-C raises KeyboardInterrupt within :data:`POLL`, and
        so does a stop request (:mod:`lapsim.interrupt`) unless ``stop_requests`` is false."""
        while not self._event.wait(POLL):
            if stop_requests:
                interrupt.check()


def _run_starts(shared: _Shared) -> tuple[list[_Run], bool]:
    """Every start in ``shared.opts.workers`` threads (one start after the other with 1).

    Returns the runs that began, in the order of the starts whatever thread ran them and
    whenever they ended, and whether Ctrl-C stopped them. Ctrl-C (KeyboardInterrupt in the
    calling thread) sets the stop flag, which every start checks before each lap simulation,
    so each returns its last accepted iterate within about one lap simulation; a second
    Ctrl-C while they finish is not caught. An error in a start stops the others and is
    raised here.
    """
    stop = shared.stop
    interrupted = False
    jobs: list = []
    done = _AllDone(len(shared.opts.starts))
    pool = futures.ThreadPoolExecutor(max_workers=shared.opts.workers,
                                      thread_name_prefix="lapsim-gates")
    try:
        try:
            for name in shared.opts.starts:
                jobs.append(pool.submit(_solve_start, name, shared))
                done.watch(jobs[-1])
            done.wait()
        except KeyboardInterrupt:
            interrupted = True
            stop.set(interrupt.reason() or "Ctrl-C")
            if len(jobs) < len(shared.opts.starts):  # interrupted while submitting
                done = _AllDone(len(jobs))
                for job in jobs:
                    done.watch(job)
            done.wait(stop_requests=False)
    finally:
        if not all(job.done() for job in jobs):  # a second Ctrl-C: stop the rest, do not wait
            stop.set("Ctrl-C")
        pool.shutdown(wait=False, cancel_futures=True)
    for job in jobs:
        if job.exception() is not None:
            raise job.exception()
    runs = [run for run in (job.result() for job in jobs) if run is not None]
    return runs, interrupted or any(run.status == "interrupted" for run in runs)


def _fingerprint(lam: np.ndarray) -> str:
    """A short hash of a line's lambdas rounded to 1e-3 (equal lines, equal fingerprints)."""
    return hashlib.sha1(np.round(lam, 3).tobytes()).hexdigest()[:10]


def _minima(track, runs, full, laps, tol) -> list[dict]:
    """Every start's minimum, fastest first; ``distinct`` marks the first of each group."""
    order = sorted(range(len(runs)), key=lambda i: laps[i])
    offsets = [lam * track.width for lam in full]
    best = offsets[order[0]] if order else None
    groups: list[int] = []
    out = []
    for i in order:
        same = next((g for g in groups if np.max(np.abs(offsets[i] - offsets[g])) <= tol), None)
        if same is None:
            groups.append(i)
        run = runs[i]
        out.append({
            "start": run.start,
            "lap_time_s": float(laps[i]),
            "start_lap_time_s": float(run.start_lap_time),
            "iterations": int(run.iterations),
            "solve_time_s": float(run.solve_time),
            "model_lap_time_s": float(run.lap_time),
            "status": run.status,
            "message": run.message,
            "distinct": same is None,
            "same_as": None if same is None else runs[same].start,
            "max_offset_to_best_m": float(np.max(np.abs(offsets[i] - best))),
            "lam_fingerprint": _fingerprint(full[i]),
        })
    return out


def optimize_gates(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress: Progress | None = None,
    gate_step: float | None = None,
    starts=STARTS,
    max_iter: int = 1000,
    tol: float = 1e-7,
    step_tol: float = 1e-4,
    max_time: float | None = None,
    direction: str = "lbfgs",
    distinct_tol: float = 0.5,
    smoothing: float | None = None,
    workers: int | None = None,
) -> LineResult:
    """Minimum-lap-time line with one lambda per design gate, multi-start descent.

    Parameters
    ----------
    track : Track
        The track; its gates carry the line.
    vehicle : Vehicle
        The car; the objective is its simulated lap time.
    margin : float, optional
        Clearance between the car's side and the edge, default 0.25 m. [m]
    progress : callable, optional
        Called after every iteration with ``iteration``, ``lap_time`` [s], ``start`` and
        ``message``, plus ``best_lap_time`` (of all starts so far) [s], ``starts_running``,
        ``starts_done`` and ``starts_total``. It is called from the worker threads (also
        with one worker), one call at a time. Raising KeyboardInterrupt in it stops the solve
        like Ctrl-C; any other exception stops every start and is raised.
    gate_step : float, optional
        Spacing of the design gates, default 10 m on a circuit and 2 m on an FS course. [m]
    starts : sequence of str or str
        Start lines, some of ``"centre"``, ``"inside"``, ``"outside"``, ``"mincurv"`` (a
        comma-separated string is accepted).
    max_iter : int
        Most iterations per start, >= 0.
    tol : float
        Converged when the relative lap-time gain stays <= tol for 5 iterations, or when no
        step gains and the smallest step would gain at most tol of the lap time even to
        first order, > 0. [-]
    step_tol : float
        The smallest step the line search tries: the largest move of a gate, > 0. [-]
    max_time : float, optional
        Wall-clock budget for all starts together; a start not begun by then is skipped. [s]
    direction : {"lbfgs", "gradient"}
        Search direction (see the module docstring).
    distinct_tol : float
        Lines closer than this everywhere are the same local minimum. [m]
    smoothing : float, optional
        Smoothing length of the descent metric (see the module docstring), >= 0; default
        two design-gate spacings. [m]
    workers : int, optional
        Threads running the starts, >= 1 (at most one per start is used); default
        ``min(len(starts), os.cpu_count())``. 1 runs them one after the other. The result
        does not depend on it (``max_time`` aside).

    Returns
    -------
    LineResult
        The fastest minimum. ``status``: "converged" (the relative gain stayed <= tol, or
        no step gains and the gradient is small), "stalled" (no step gains although the
        gradient promises a gain: the lap time jumps at a discrete switch of the simulation,
        the message says where), "max_iterations" (iteration limit or time limit),
        "interrupted" (Ctrl-C; the best line so far), "not_improved" (no start improved on
        its start line) or "solver_failed" (the car stalls on every start line).
        ``history``: lap time per iteration of the returned start [s]. ``extra``:
        ``local_minima`` (list of dicts: ``start``, ``lap_time_s``, ``start_lap_time_s``,
        ``iterations``, ``solve_time_s`` (wall clock of that start), ``status``, ``message``,
        ``distinct``, ``same_as``, ``max_offset_to_best_m``, ``lam_fingerprint``),
        ``start``, ``gate_step_m``,
        ``design_gates``, ``model_lap_time_s`` (the objective on the sampled spline) [s],
        ``total_iterations``, ``lap_evaluations``, ``gradient_evaluations``, ``workers``.

    Examples
    --------
    >>> from lapsim import load_track, load_vehicle
    >>> res = optimize_gates(load_track("fsg"), load_vehicle("fsae"), starts="centre")
    >>> res.lap_time < 23.6
    True
    """
    from lapsim.simulate.lap import packed

    started = time.perf_counter()
    opts = _check_options(track, gate_step, starts, max_iter, tol, step_tol, max_time, direction,
                          distinct_tol, smoothing, workers)
    lo_full, hi_full = lambda_limits(track, vehicle, margin)
    gates = design_gates(track, opts.gate_step)
    shared = _Shared(track, vehicle, packed(vehicle), gates, lo_full, hi_full, margin, opts,
                     None if opts.max_time is None else started + opts.max_time,
                     _StopFlag(), _Reporter(progress, len(opts.starts)))
    runs, interrupted = _run_starts(shared)
    runs = [r for r in runs if math.isfinite(r.lap_time)]
    if not runs:
        lam = np.clip(offset_to_lambda(track, np.zeros(len(track))), lo_full, hi_full)
        status = "interrupted" if interrupted else "solver_failed"
        return make_result(track, vehicle, "gates", lam, status=status,
                           message="no start line could be evaluated", iterations=0,
                           started=started, extra={"local_minima": []})
    full = [r.line_lam for r in runs]
    laps = [r.line_lap_time for r in runs]
    minima = _minima(track, runs, full, laps, opts.distinct_tol)
    b = int(np.argmin(laps))
    best = runs[b]
    status = "interrupted" if interrupted else best.status
    if status in SUCCESSFUL and best.line_lap_time >= best.history[0] and \
            best.line_iteration == 0:
        status = "not_improved"
    distinct = sum(m["distinct"] for m in minima)
    message = (f"best of {len(runs)} start(s): {best.start}, {distinct} distinct local "
               f"minim{'um' if distinct == 1 else 'a'}; {best.message}")
    extra = {
        "local_minima": minima,
        "start": best.start,
        "gate_step_m": float(opts.gate_step),
        "design_gates": int(len(gates)),
        "model_lap_time_s": float(best.lap_time),
        "returned_iteration": int(best.line_iteration),
        "total_iterations": int(sum(r.iterations for r in runs)),
        "lap_evaluations": int(sum(r.evaluations for r in runs)),
        "gradient_evaluations": int(sum(r.gradients for r in runs)),
        "workers": int(opts.workers),
    }
    return make_result(track, vehicle, "gates", full[b], status=status, message=message,
                       iterations=best.iterations, started=started, history=best.history,
                       extra=extra)
