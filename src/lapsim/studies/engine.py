"""One engine for every study: run ``task(0) ... task(count - 1)`` on local threads or on a
Dask cluster, with a progress callback, a stop request and each result as it arrives.

Every study that runs many independent laps (a sweep's points, a tyre-pressure search's sweep
and its searches from each guess) hands them to :func:`run_tasks`:

- **Locally** (the default) the tasks run on ``workers`` threads (default: the machine's
  cores). The compiled lap simulation releases the GIL, so threads run laps in parallel and
  share the track and the car without copying them.
- **On a Dask cluster** (``scheduler="tcp://host:8786"``, the address of a running ``dask
  scheduler`` with ``dask worker`` processes attached) the task is pickled (cloudpickle) and
  sent once, and the indices are submitted against it. The scheduler and the workers must
  have lapsim installed, the same version (Dask's rule: one software environment): the
  workers unpickle the task and run it, and numba compiles lapsim's kernels there on the
  first call, or loads them from lapsim's compiled-code cache when the workers share the
  install (:mod:`lapsim._jit`).

In both cases only a few tasks per worker thread are queued at a time
(:data:`IN_FLIGHT_PER_THREAD`, :data:`DASK_IN_FLIGHT_PER_THREAD`), so a stop request is
honoured within a few tasks and a 100 000-point sweep does not make 100 000 futures at once.
``stop()`` is asked after each result: when it says ``True`` the running tasks finish, no
more start, and the status is ``"interrupted"``.

A task catches its own errors into its result (a failed point is a row of the sweep). A task
that raises all the same ends the run: the exception is raised by :func:`run_tasks` once the
running tasks have ended. A task whose worker died under it is lost, not failed (Dask retries
it on other workers a few times, then gives up with ``KilledWorker``; lapsim submits it
:data:`LOST_RETRIES` more time): with ``on_lost`` it becomes ``on_lost(index, message)`` and
the others go on; without, :class:`TaskLost` is raised. A cluster that goes away (the
scheduler stops) raises :class:`ClusterLost`. Both carry the results that did arrive
(:attr:`EngineError.results`), which ``on_result`` has seen as well.

>>> run_tasks(lambda i: i * i, 4, workers=2)
([0, 1, 4, 9], 'complete')
>>> run_tasks(lambda i: i * i, 4, workers=1, skip={1, 2})
([0, None, None, 9], 'complete')
"""

from __future__ import annotations

import itertools
import math
import os
import time
import uuid
from collections.abc import Callable, Collection, Iterator
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ThreadPoolExecutor, wait
from typing import Any, Generic, TypeVar

from lapsim.errors import LapsimError

T = TypeVar("T")

#: Seconds to reach a Dask scheduler (and for it to have a worker) before giving up. [s]
CONNECT_TIMEOUT = 5.0
#: Tasks queued per local thread at once (one running, one waiting to start).
IN_FLIGHT_PER_THREAD = 2
#: Tasks queued per Dask worker thread at once: more than locally, to cover the round trip
#: through the scheduler (measured in benchmarks/bench_sweep.py).
DASK_IN_FLIGHT_PER_THREAD = 4
#: Times a task lost with its worker is submitted again, alone, before it counts as lost
#: (Dask has already retried it on other workers, but a task queued behind the one that
#: killed a worker dies with it, through no fault of its own).
LOST_RETRIES = 1
#: Seconds without a single result, while the client has lost its scheduler, before the
#: cluster counts as gone. [s]
LOST_AFTER = 10.0
#: How often the Dask loop wakes to ask ``stop()`` and check the connection when no result
#: arrives. [s]
_POLL = 0.2


class EngineError(LapsimError):
    """The run could not finish; :attr:`results` holds what did arrive (None elsewhere)."""

    def __init__(self, message: str, results: list[Any] | None = None):
        super().__init__(message)
        self.results: list[Any] = [] if results is None else results


class TaskLost(EngineError):
    """A task was lost with the worker that ran it (and no ``on_lost`` was given)."""


class ClusterLost(EngineError):
    """The Dask scheduler went away during the run."""


class SchedulerUnreachable(LapsimError):
    """No Dask scheduler answers at the address given (or it has no workers)."""


def run_tasks(
    task: Callable[[int], T],
    count: int,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
    on_result: Callable[[int, T], None] | None = None,
    skip: Collection[int] = (),
    on_lost: Callable[[int, str], T] | None = None,
) -> tuple[list[T | None], str]:
    """Run ``task(i)`` for every ``i`` in ``range(count)`` not in ``skip``.

    Parameters
    ----------
    task : callable
        ``task(index) -> result``. With ``scheduler`` it must pickle (cloudpickle: a
        module-level function or callable object, or a closure over picklable data).
    count : int
        Number of tasks, indices ``0 .. count - 1``.
    workers : int, optional
        Local threads (default: the machine's cores); ignored with ``scheduler``, where the
        cluster's worker threads run the tasks.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://127.0.0.1:8786``); default: run locally.
    progress : callable, optional
        ``progress(done, count)`` after each result; ``done`` counts the skipped indices too
        (it is called once with their number before the first task when there are some).
    stop : callable, optional
        Asked after each result (and a few times a second on a cluster); ``True`` lets the
        running tasks end and starts no more.
    on_result : callable, optional
        ``on_result(index, result)`` as each result arrives (in the calling thread, in the
        order they arrive): to save results as they come.
    skip : collection of int
        Indices not to run (those a resumed study already has); their results are None.
    on_lost : callable, optional
        ``on_lost(index, message) -> result`` for a task lost with its worker; default: raise
        :class:`TaskLost`.

    Returns
    -------
    (results, status)
        ``results[i]`` is task i's result, None where it did not run; ``status`` is
        ``"complete"`` when every index outside ``skip`` ran, else ``"interrupted"``.

    Raises
    ------
    SchedulerUnreachable
        No scheduler answers at ``scheduler`` within :data:`CONNECT_TIMEOUT`, or it has no
        worker by then.
    TaskLost, ClusterLost
        A task or the whole cluster was lost (see the module's text).
    """
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    skipped = {int(i) for i in skip if 0 <= int(i) < count}
    todo = [i for i in range(count) if i not in skipped]
    run: _Run[T] = _Run(count, len(skipped), progress, on_result)
    if skipped and progress is not None:
        progress(len(skipped), count)
    if scheduler is None:
        n = max(1, workers if workers is not None else (os.cpu_count() or 1))
        stopped = _run_local(task, todo, n, run, stop)
    else:
        stopped = _run_dask(task, todo, scheduler, run, stop, on_lost)
    complete = not stopped and run.done == count
    return run.results, "complete" if complete else "interrupted"


class _Run(Generic[T]):
    """The results as they arrive, and the callbacks told of each."""

    def __init__(self, count, skipped, progress, on_result):
        self.results: list[T | None] = [None] * count
        self.count = count
        self.done = skipped
        self.progress = progress
        self.on_result = on_result

    def arrived(self, index: int, value: T) -> None:
        self.results[index] = value
        self.done += 1
        if self.on_result is not None:
            self.on_result(index, value)
        if self.progress is not None:
            self.progress(self.done, self.count)


def _run_local(task, todo: list[int], n: int, run: _Run, stop) -> bool:
    """The tasks on ``n`` threads; returns whether ``stop()`` ended the run early."""
    stopped = False
    pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="lapsim-task")
    pending: dict[Future, int] = {}
    queue = iter(todo)

    def fill() -> None:
        for index in queue:
            pending[pool.submit(task, index)] = index
            if len(pending) >= IN_FLIGHT_PER_THREAD * n:
                break

    try:
        fill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=pending.__getitem__):
                run.arrived(pending.pop(fut), fut.result())
            if stop is not None and stop():
                stopped = True
                continue  # let the running tasks end, start no more
            fill()
    finally:
        # on an error (a task's own, or KeyboardInterrupt) the queued tasks never start; the
        # running ones end (a thread cannot be stopped)
        pool.shutdown(wait=True, cancel_futures=True)
    return stopped


def _probe(address: str) -> None:
    """Reach the scheduler once, with a short timeout, before a Client is made: a Client whose
    connection fails cannot be closed cleanly (its finalizer times out)."""
    import asyncio

    from distributed.comm import connect

    async def reach() -> None:
        comm = await connect(address, timeout=CONNECT_TIMEOUT)
        await comm.close()

    try:
        asyncio.run(reach())
    except Exception as exc:  # a refused or timed-out connection, a bad address, not Dask
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, OSError | TimeoutError) and "Timed out" in reason:
            reason = f"no answer within {CONNECT_TIMEOUT:g} s"
        elif not isinstance(exc, OSError | TimeoutError | ValueError | TypeError):
            reason = f"it does not speak Dask's protocol ({type(exc).__name__})"
        raise SchedulerUnreachable(
            f"--scheduler {address}: cannot reach a Dask scheduler there: {reason}; start one "
            "with `dask scheduler` (and workers with `dask worker ADDRESS`), or check the "
            "address"
        ) from None


def _loads(data: bytes) -> Any:
    """What a Dask worker runs to hold the task: it unpickled (see :func:`_submit_all`)."""
    import cloudpickle  # type: ignore[import-untyped]  # no py.typed, no stubs

    return cloudpickle.loads(data)


def _call(task: Callable[[int], Any], index: int) -> Any:
    """What a Dask worker runs: the scattered task at one index."""
    return task(index)


def _run_dask(task, todo: list[int], address: str, run: _Run, stop, on_lost) -> bool:
    """The tasks on the Dask cluster at ``address``; returns whether ``stop()`` ended the run
    early."""
    _probe(address)
    from distributed import Client

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except Exception as exc:
        raise SchedulerUnreachable(f"--scheduler {address}: cannot connect: {exc}") from None
    try:
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except TimeoutError:
            raise SchedulerUnreachable(
                f"--scheduler {address}: the Dask scheduler has no workers (waited "
                f"{CONNECT_TIMEOUT:g} s); start some with `dask worker {address}`"
            ) from None
        if not todo:
            return False
        return _submit_all(client, task, todo, address, run, stop, on_lost)
    finally:
        _close(client)


def _submit_all(client, task, todo, address, run: _Run, stop, on_lost) -> bool:
    from distributed import wait as dask_wait

    prefix = f"lapsim-task-{uuid.uuid4().hex[:12]}-"
    # the task goes to the scheduler once, pickled, as the argument of a task of its own
    # rather than as scattered data: the workers unpickle it and fetch it from each other, a
    # copy lost with a worker is made again instead of failing every task that needs it, and
    # the scheduler handles bytes, not the track and the car
    import cloudpickle

    remote = client.submit(_loads, cloudpickle.dumps(task), key=f"{prefix}task", pure=False)
    pending: dict[Any, int] = {}  # future -> index
    queue: Iterator[int] = iter(todo)
    threads = _Threads(client)

    tries: dict[int, int] = {}  # index -> times submitted again after it was lost
    again: list[int] = []  # lost indices to submit again

    def fill() -> None:
        if again:  # a lost task runs again alone, once the others have ended: a task queued
            if not pending:  # behind the one that killed a worker then survives, that one not
                index = again.pop(0)
                key = f"{prefix}{index}-{tries[index]}"
                pending[client.submit(_call, remote, index, key=key, pure=False)] = index
            return
        room = DASK_IN_FLIGHT_PER_THREAD * threads() - len(pending)
        batch = list(itertools.islice(queue, max(room, 0)))
        if batch:  # one message for the batch
            keys = [f"{prefix}{i}-0" for i in batch]
            futures = client.map(_call, [remote] * len(batch), batch, key=keys, pure=False)
            pending.update(zip(futures, batch, strict=True))

    stopped = False
    quiet_since = time.monotonic()
    fill()
    while pending or (again and not stopped):
        if not pending:
            fill()
        try:  # the futures as they complete, waking now and then to ask stop() and the link
            with client.as_current():
                done = dask_wait(list(pending), timeout=_POLL, return_when="FIRST_COMPLETED").done
        except TimeoutError:
            done = set()
        except CancelledError:  # some were cancelled: those are done too
            done = {f for f in pending if f.done()}
        if any(f.cancelled() for f in done) and client.status != "running":
            raise ClusterLost(
                f"--scheduler {address}: lost the connection to the Dask scheduler "
                f"({len(pending) + len(again)} tasks unfinished)",
                run.results,
            )
        if not done:
            if stop is not None and not stopped and stop():
                stopped = True
            if client.status != "running" and time.monotonic() - quiet_since > LOST_AFTER:
                raise ClusterLost(
                    f"--scheduler {address}: lost the connection to the Dask scheduler "
                    f"({len(pending) + len(again)} tasks unfinished)",
                    run.results,
                )
            continue
        quiet_since = time.monotonic()
        ended = sorted(done, key=pending.__getitem__)
        finished = [f for f in ended if f.status == "finished"]
        values = dict(zip(finished, client.gather(finished), strict=True))  # one round trip
        for fut in ended:
            index = pending.pop(fut)
            if fut in values:
                value = values[fut]
            else:
                lost = _lost(fut)  # raises the task's own error
                if tries.get(index, 0) < LOST_RETRIES and not stopped:
                    tries[index] = tries.get(index, 0) + 1
                    again.append(index)
                    fut.release()
                    continue
                message = f"task {index + 1} was lost: {lost} (--scheduler {address})"
                if on_lost is None:
                    raise TaskLost(message, run.results)
                value = on_lost(index, message)
            fut.release()
            run.arrived(index, value)
        if stop is not None and not stopped and stop():
            stopped = True
        if not stopped:
            fill()
    return stopped


class _Threads:
    """The cluster's worker threads (at least 1), asked of the scheduler at most once a
    second: workers may join or leave during a run."""

    def __init__(self, client):
        self.client = client
        self.count = 1
        self.asked = -math.inf

    def __call__(self) -> int:
        now = time.monotonic()
        if now - self.asked > 1.0 and self.client.status == "running":
            self.count = max(1, sum(self.client.nthreads().values()))
            self.asked = now
        return self.count


def _lost(fut) -> str:
    """Why a future that did not finish was lost; the task's own error is raised instead."""
    from distributed import KilledWorker

    if fut.status == "error":
        if not isinstance(fut.exception(), KilledWorker):
            fut.result()  # the task's own error: raise it, with its traceback
        return "the Dask workers running it died"
    # cancelled: the scheduler forgot it (it restarted, or lost every worker)
    return f"the Dask scheduler dropped it ({fut.status})"


def _close(client) -> None:
    """Close the client. When the scheduler is gone, the client's attempt to reconnect is cut
    short by the close, which distributed logs as an error with its traceback: that says
    nothing the caller's ClusterLost does not, so its logger is quiet for the close."""
    import logging

    quiet = client.status != "running"
    log = logging.getLogger("distributed.client")
    level = log.level
    if quiet:
        log.setLevel(logging.CRITICAL)
    try:
        client.close(timeout=CONNECT_TIMEOUT)
    except Exception:  # pragma: no cover - the connection is gone: nothing left to close
        log.debug("closing the Dask client failed", exc_info=True)
    finally:
        log.setLevel(level)


__all__ = [
    "CONNECT_TIMEOUT",
    "ClusterLost",
    "EngineError",
    "SchedulerUnreachable",
    "TaskLost",
    "run_tasks",
]
