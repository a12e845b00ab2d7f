"""The starts side by side in worker threads: the shared stop flag (Ctrl-C, a callback that
raises KeyboardInterrupt, an error in one start), the thread-safe progress reporter, and the
wait that stays responsive to Ctrl-C."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from concurrent import futures
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim import interrupt
from lapsim.optimize.diagnostics import StartStop, StopReason
from lapsim.optimize.gates.descent import _descend, _Run
from lapsim.optimize.gates.problem import _Problem, _Stopped
from lapsim.optimize.gates.starts import start_lines
from lapsim.optimize.result import LineStatus

if TYPE_CHECKING:
    from lapsim.optimize.gates.options import _Options


Progress = Callable[[dict[str, Any]], None]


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
            info = dict(
                info,
                best_lap_time=self._best,
                starts_running=self._running,
                starts_done=self._done,
                starts_total=self._total,
            )
            if self._total > 1:
                info["message"] += (
                    f"; {self._running} of {self._total} starts running, best {self._best:.3f} s"
                )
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
    problem = _Problem(
        sh.track,
        sh.vehicle,
        sh.pv,
        sh.gates,
        lam_start,
        sh.lo_full,
        sh.hi_full,
        sh.opts.smoothing,
        stop=sh.stop,
    )
    run = _Run(name, lam_start.copy(), math.inf, math.inf)
    sh.report.started()
    try:
        _descend(problem, run, sh.opts, sh.report, sh.deadline)
    except _Stopped:
        run.stop = _interrupted(sh.stop)
    except KeyboardInterrupt:  # raised by the progress callback: stop every start
        sh.stop.set(f"KeyboardInterrupt in the progress callback, start {name}")
        run.stop = _interrupted(sh.stop)
    finally:
        sh.report.finished()
    run.evaluations = problem.evaluations + problem.gradients
    run.gradients = problem.gradients
    if math.isfinite(run.lap_time) and run.line_iteration != run.iterations:
        run.check(problem, run.lam, run.iterations)  # the line as returned, at the last iterate
    run.solve_time = time.perf_counter() - began
    return run


def _interrupted(stop: _StopFlag) -> StartStop:
    return StartStop(
        status=LineStatus.INTERRUPTED,
        reason=StopReason.INTERRUPTED,
        message=f"interrupted ({stop.reason})",
    )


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
    pool = futures.ThreadPoolExecutor(
        max_workers=shared.opts.workers, thread_name_prefix="lapsim-gates"
    )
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
    return runs, interrupted or any(run.stop.status == LineStatus.INTERRUPTED for run in runs)
