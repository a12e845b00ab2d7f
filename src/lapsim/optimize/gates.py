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
has converged ("no step larger than ``step_tol`` in lambda gains lap time"). A start also
converges when the relative gain stays <= ``tol`` for :data:`PATIENCE` iterations, and stops at
``max_iter`` iterations or at the ``max_time`` budget ("max_iterations").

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
"""

from __future__ import annotations

import hashlib
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as splinalg

from lapsim.errors import LapsimError
from lapsim.optimize import gates_gradient as gg
from lapsim.optimize.common import lambda_limits, make_result, offset_to_lambda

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


def _number(track, name, value, *, zero_ok: bool = False) -> float:
    """A finite option value > 0 (>= 0 with ``zero_ok``), else a LapsimError naming it."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise LapsimError(f"{track.name}: gates option {name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not (math.isfinite(out) and (out >= 0 if zero_ok else out > 0)):
        raise LapsimError(f"{track.name}: gates option {name} must be {'>=' if zero_ok else '>'} 0, "
                          f"got {value!r}")
    return out


def _check_options(track, gate_step, starts, max_iter, tol, step_tol, max_time, direction,
                   distinct_tol, smoothing) -> _Options:
    gate_step = DEFAULT_GATE_STEP[track.kind] if gate_step is None else _number(
        track, "gate_step", gate_step)
    if isinstance(starts, str):
        starts = tuple(s.strip() for s in starts.split(",") if s.strip())
    starts = tuple(starts)
    bad = [s for s in starts if s not in STARTS]
    if bad or not starts:
        raise LapsimError(f"{track.name}: gates option starts must name some of {', '.join(STARTS)}, "
                          f"got {starts!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise LapsimError(f"{track.name}: gates option max_iter must be an integer >= 0, got {max_iter!r}")
    if direction not in ("lbfgs", "gradient"):
        raise LapsimError(f"{track.name}: gates option direction must be 'lbfgs' or 'gradient', "
                          f"got {direction!r}")
    return _Options(
        gate_step, tuple(dict.fromkeys(starts)), int(max_iter), _number(track, "tol", tol),
        _number(track, "step_tol", step_tol),
        None if max_time is None else _number(track, "max_time", max_time), direction,
        _number(track, "distinct_tol", distinct_tol),
        (SMOOTHING_GATES * gate_step if smoothing is None
         else _number(track, "smoothing", smoothing, zero_ok=True)),
        SECTOR_GATES,
    )


def design_gates(track: Track, gate_step: float) -> np.ndarray:
    """Station indices of about one design gate per ``gate_step`` [m] (open: both ends).

    >>> from lapsim.track.catalog import load_track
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


class _Problem:
    """The lap time on the spline through the design gates, its bounds and counters."""

    def __init__(self, track, vehicle, pv, gates, lam_start, lo_full, hi_full, smoothing):
        self.track, self.vehicle = track, vehicle
        self.spline = gg.build_spline(track, gates, lam_start)
        self.pv = pv
        self.lo, self.hi = lo_full[gates], hi_full[gates]
        self.lo_full, self.hi_full = lo_full, hi_full
        self.width = track.width[gates]
        self._solve = _smoothing_metric(self.spline.knots, track.closed, smoothing)
        self._stations = None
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

    def value(self, lam):
        self.evaluations += 1
        return gg.lap_time(self.spline, self.pv, lam)

    def value_grad(self, lam):
        self.gradients += 1
        t, g, _ = gg.lap_time_gradient(self.spline, self.pv, lam)
        return t, g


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
    for (s, y, rho), a in zip(pairs, reversed(alphas)):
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


def _descend(problem: _Problem, run: _Run, opts: _Options, progress, deadline) -> _Run:
    """Projected L-BFGS / steepest descent with Armijo backtracking from ``run.lam``.

    Gates where a discrete switch of the simulation blocked every step (see
    :func:`_sector_steps`) are held, like gates at a bound, until no other step gains; then
    they are released once more before the start counts as converged.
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
        bound = ((lam <= lo + 1e-12) & (grad > 0)) | ((lam >= hi - 1e-12) & (grad < 0))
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
            run.status = "converged"
            run.message = f"no step larger than {opts.step_tol:g} in lambda gains lap time"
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
            run.status = "converged"
            run.message = f"relative gain <= {opts.tol:g} in {PATIENCE} iterations in a row"
            return run
    run.status = "max_iterations" if opts.max_iter > 0 else "not_improved"
    run.message = f"stopped after max_iter = {opts.max_iter} iterations"
    return run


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
            "model_lap_time_s": float(run.lap_time),
            "status": run.status,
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
        ``message``; raising KeyboardInterrupt in it stops the solve like Ctrl-C.
    gate_step : float, optional
        Spacing of the design gates, default 10 m on a circuit and 2 m on an FS course. [m]
    starts : sequence of str or str
        Start lines, some of ``"centre"``, ``"inside"``, ``"outside"``, ``"mincurv"`` (a
        comma-separated string is accepted).
    max_iter : int
        Most iterations per start, >= 0.
    tol : float
        Converged when the relative lap-time gain stays <= tol for 5 iterations, > 0. [-]
    step_tol : float
        Converged when no step moving a gate by more than this gains enough, > 0. [-]
    max_time : float, optional
        Wall-clock budget for all starts together. [s]
    direction : {"lbfgs", "gradient"}
        Search direction (see the module docstring).
    distinct_tol : float
        Lines closer than this everywhere are the same local minimum. [m]
    smoothing : float, optional
        Smoothing length of the descent metric (see the module docstring), >= 0; default
        two design-gate spacings. [m]

    Returns
    -------
    LineResult
        The fastest minimum. ``status``: "converged", "max_iterations" (iteration limit or
        time limit), "interrupted" (Ctrl-C; the best line so far), "not_improved" (no start
        improved on its start line) or "solver_failed" (the car stalls on every start line).
        ``history``: lap time per iteration of the returned start [s]. ``extra``:
        ``local_minima`` (list of dicts: ``start``, ``lap_time_s``, ``start_lap_time_s``,
        ``iterations``, ``status``, ``distinct``, ``same_as``, ``max_offset_to_best_m``,
        ``lam_fingerprint``), ``start``, ``gate_step_m``, ``design_gates``,
        ``model_lap_time_s`` (the objective on the sampled spline) [s],
        ``total_iterations``, ``lap_evaluations``, ``gradient_evaluations``.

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
                          distinct_tol, smoothing)
    lo_full, hi_full = lambda_limits(track, vehicle, margin)
    gates = design_gates(track, opts.gate_step)
    pv = packed(vehicle)
    deadline = None if opts.max_time is None else started + opts.max_time
    runs: list[_Run] = []
    problems: list[_Problem] = []
    interrupted = False
    evaluations = [0, 0]
    try:
        lines = start_lines(track, vehicle, opts.starts, lo_full, hi_full, margin)
        for name, lam_start in lines.items():
            problem = _Problem(track, vehicle, pv, gates, lam_start[gates], lo_full, hi_full,
                               opts.smoothing)
            run = _Run(name, lam_start[gates].copy(), math.inf, math.inf)
            runs.append(run)
            problems.append(problem)
            try:
                _descend(problem, run, opts, progress, deadline)
            finally:
                evaluations[0] += problem.evaluations + problem.gradients
                evaluations[1] += problem.gradients
            if deadline is not None and time.perf_counter() > deadline:
                break
    except KeyboardInterrupt:
        interrupted = True
        if runs:
            runs[-1].status, runs[-1].message = "interrupted", "interrupted"
    done = [i for i, r in enumerate(runs) if math.isfinite(r.lap_time)]
    if not done:
        lam = np.clip(offset_to_lambda(track, np.zeros(len(track))), lo_full, hi_full)
        status = "interrupted" if interrupted else "solver_failed"
        return make_result(track, vehicle, "gates", lam, status=status,
                           message="no start line could be evaluated", iterations=0,
                           started=started, extra={"local_minima": []})
    runs = [runs[i] for i in done]
    problems = [problems[i] for i in done]
    for problem, run in zip(problems, runs):
        if run.line_iteration != run.iterations:
            run.check(problem, run.lam, run.iterations)
    full = [r.line_lam for r in runs]
    laps = [r.line_lap_time for r in runs]
    minima = _minima(track, runs, full, laps, opts.distinct_tol)
    b = int(np.argmin(laps))
    best = runs[b]
    status = "interrupted" if interrupted else best.status
    if status == "converged" and best.line_lap_time >= best.history[0] and \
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
        "lap_evaluations": int(evaluations[0]),
        "gradient_evaluations": int(evaluations[1]),
    }
    return make_result(track, vehicle, "gates", full[b], status=status, message=message,
                       iterations=best.iterations, started=started, history=best.history,
                       extra=extra)
