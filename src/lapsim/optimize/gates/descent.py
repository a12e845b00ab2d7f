"""One start's descent: projected L-BFGS (or preconditioned steepest descent) with an Armijo
line search, sector steps past discrete switches of the simulation, and the tests that end a
start ("converged", "stalled", "max_iterations": a :class:`StartStop` with its figures)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lapsim.optimize.diagnostics import StartStop, StopReason
from lapsim.optimize.gates.problem import MAX_MOVE
from lapsim.optimize.result import LineStatus

if TYPE_CHECKING:
    from lapsim.optimize.gates.options import _Options
    from lapsim.optimize.gates.problem import _Problem


#: Iterations in a row with a relative gain below ``tol`` before a start counts as converged.
PATIENCE = 5
ARMIJO = 1e-4  # [-] sufficient-decrease constant c
MEMORY = 8  # L-BFGS pairs kept
MAX_HALVINGS = 40
#: Every this many iterations the line is also simulated as returned (``track.line``).
CHECK_EVERY = 5


#: How a start stands until it ends.
_NOT_ENDED = StartStop(
    status=LineStatus.MAX_ITERATIONS, message="", reason=StopReason.ITERATION_LIMIT
)


@dataclass(slots=True)
class _Run:
    """One start's descent: the best lambdas at the design gates and how it went."""

    start: str
    lam: np.ndarray
    lap_time: float  # [s] on the sampled spline
    start_lap_time: float  # [s]
    history: list = field(default_factory=list)
    iterations: int = 0
    stop: StartStop = _NOT_ENDED
    line_lap_time: float = math.inf  # [s] best lap time on track.line of the checked iterates
    line_lam: np.ndarray | None = None  # its lambdas at every station
    line_iteration: int = -1
    start_line_lap_time: float = math.inf  # [s] the start's lap time on track.line
    evaluations: int = 0  # lap simulations on the sampled spline, with or without gradient
    gradients: int = 0  # of which with the gradient
    solve_time: float = 0.0  # [s] wall-clock time of the start, its start line included

    def check(self, problem: _Problem, lam, iteration: int) -> None:
        """Simulate ``track.line`` through ``lam`` and keep it if it is the fastest so far."""
        full = problem.station_lambda(lam)
        lap = problem.line_lap_time(full)
        if lap < self.line_lap_time:
            self.line_lap_time, self.line_lam, self.line_iteration = lap, full, iteration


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
            found = _line_search(
                problem, lam, value, grad, d, min(1.0, _first_step(problem, d)), opts.step_tol
            )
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


def _stall(problem: _Problem, lam, trial, promised: float, step_tol: float) -> StartStop:
    """The stall of a start whose step from ``lam`` to ``trial`` gains nothing though the
    gradient promises ``promised`` [s]: its actual change of the lap time, and where the gear
    choice or a shift switches along the line (the switch whose stretch, up to the next
    switch, changes the lap time most)."""
    dt0, gear0, shift0, distance = problem.decisions(lam)
    dt1, gear1, shift1, _ = problem.decisions(trial)
    step = float(np.max(np.abs(trial - lam)))
    change = float(np.sum(dt1) - np.sum(dt0))
    text = (
        f"stalled: no step along the gradient gains, down to the smallest ({step_tol:g} in "
        f"lambda); the smallest trial step ({step:.2g} in lambda) should gain "
        f"{promised:.2g} s and changes the lap time by {change:+.2g} s"
    )
    changed = np.flatnonzero((gear0 != gear1) | (shift0 != shift1))
    places, at, jump = len(changed), None, None
    if places:
        firsts = changed[np.concatenate([[True], np.diff(changed) > 1])]
        ends = np.append(firsts[1:], len(dt0))
        jumps = np.array([np.sum(dt1[a:b] - dt0[a:b]) for a, b in zip(firsts, ends, strict=True)])
        jumps[-1] += np.sum(dt1[: firsts[0]] - dt0[: firsts[0]])
        k = int(np.argmax(np.abs(jumps)))
        places, at, jump = len(firsts), float(distance[firsts[k]]), float(jumps[k])
        where = f"at s = {at:.0f} m of the line ({jump:+.2g} s up to the next)"
        if places > 1:
            where = f"in {places} places, most {where}"
        text += f": the gear choice or a shift switches {where}"
    else:
        text += ", with no gear or shift switching (the lap time is not smooth there)"
    return StartStop(
        status=LineStatus.STALLED,
        message=text,
        reason=StopReason.SWITCH,
        promised_gain=promised,
        trial_step=step,
        actual_change=change,
        switch_places=places,
        switch_distance=at,
        switch_change=jump,
    )


def _no_step_gains(problem: _Problem, lam, value, grad, opts: _Options) -> StartStop:
    """How a start ends when no step gains. "converged" when the gradient promises no gain
    worth having for the smallest trial step (pushed inside the bounds, it gains at most
    ``tol`` of the lap time to first order, or loses); else "stalled": the gradient promises
    a gain there but the lap time jumps, at a discrete switch of the simulation."""
    trial, promised = _smallest_trial(problem, lam, grad, opts.step_tol)
    if promised <= 0.0:
        return StartStop(
            status=LineStatus.CONVERGED,
            reason=StopReason.BOUNDS,
            promised_gain=promised,
            message=f"the bounds block the gradient: the smallest trial step along it "
            f"{_first_order(promised)}, and no step gains",
        )
    if promised <= opts.tol * value:
        return StartStop(
            status=LineStatus.CONVERGED,
            reason=StopReason.SMALL_GRADIENT,
            promised_gain=promised,
            message=f"projected gradient small: the smallest trial step along it "
            f"{_first_order(promised)} (<= tol x lap time), and no step gains",
        )
    return _stall(problem, lam, trial, promised, opts.step_tol)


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
        run.stop = StartStop(
            status=LineStatus.SOLVER_FAILED,
            reason=StopReason.START_STALLS,
            message="the car stalls on the start line",
        )
        return run
    run.check(problem, lam, 0)
    run.start_line_lap_time = run.line_lap_time
    pairs: list = []
    quiet = 0
    held = np.zeros(len(lam), dtype=bool)
    for k in range(1, opts.max_iter + 1):
        if deadline is not None and time.perf_counter() > deadline:
            run.stop = StartStop(
                status=LineStatus.MAX_ITERATIONS,
                reason=StopReason.TIME_LIMIT,
                message="stopped at the time limit (max_time)",
            )
            return run
        bound = _at_bound(problem, lam, grad)
        found = _step(problem, lam, value, grad, ~bound & ~held, pairs, opts)
        while found is None:
            trial, t_value, gained, blocked = _sector_steps(
                problem, lam, value, grad, ~bound & ~held, opts.sector, opts.step_tol
            )
            held |= blocked
            if gained:
                found = (trial, t_value, "sector steps")
            elif held.any():
                held[:] = False  # release the held gates once: has a switch moved?
                pairs.clear()
                found = _step(problem, lam, value, grad, ~bound, pairs, opts)
                if found is None:
                    trial, t_value, gained, _ = _sector_steps(
                        problem, lam, value, grad, ~bound, opts.sector, opts.step_tol
                    )
                    found = (trial, t_value, "sector steps") if gained else False
            else:
                found = False
        if found is False:
            run.stop = _no_step_gains(problem, lam, value, grad, opts)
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
            progress(
                {
                    "iteration": k,
                    "lap_time": value,
                    "start": run.start,
                    "message": f"start {run.start}, {how}",
                }
            )
        quiet = quiet + 1 if gain <= opts.tol else 0
        if quiet >= PATIENCE:
            _, promised = _smallest_trial(problem, lam, grad, opts.step_tol)
            run.stop = StartStop(
                status=LineStatus.CONVERGED,
                reason=StopReason.RELATIVE_GAIN,
                promised_gain=promised,
                message=f"relative gain <= {opts.tol:g} in {PATIENCE} iterations in a row (the "
                f"smallest trial step along the projected gradient {_first_order(promised)})",
            )
            return run
    run.stop = StartStop(
        status=LineStatus.MAX_ITERATIONS if opts.max_iter > 0 else LineStatus.NOT_IMPROVED,
        reason=StopReason.ITERATION_LIMIT,
        message=f"stopped after max_iter = {opts.max_iter} iterations",
    )
    return run
