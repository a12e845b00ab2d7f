"""Drawing a run's figures: in this process, or in worker processes started with the command.

Importing matplotlib takes about half a second, as long as drawing two figures; a command
that draws them in-process pays both after its computation. :class:`WorkerFigures` starts
:data:`WORKERS` worker processes (``python -m lapsim.cli.figure_worker``) when the command
starts, so the import overlaps the computation (the machine has a core to spare while the
compiled kernel runs), and the figures are drawn side by side once the results are known.
Either way, :meth:`Figures.wait` returns only when every file is written, so the run folder
is still committed whole.

The workers run in their own session, so Ctrl-C reaches only the command (which decides what
an interrupt means); they end when the command closes their input, or exits. Should one die,
or a figure's data not travel to it, that figure is drawn in-process instead.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

#: Worker processes. One: a second would draw beside it, but starting it takes as much
#: processor time as drawing two figures, time the command's own computation then lacks on
#: a two-core machine.
WORKERS = 1
#: Seconds a worker is given to end once its input is closed, before it is killed.
CLOSE_TIMEOUT = 5.0
_LENGTH = struct.Struct("<Q")


def draw(figure: str, path: Path, *args: Any) -> None:
    """Draw ``lapsim.report.plots.<figure>(*args)`` and save it to ``path`` (atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    from lapsim.report import plots, setup_plots

    plot = getattr(plots, figure, None) or getattr(setup_plots, figure)
    plots.save_figure(plot(*args), path)


def send(stream: IO[bytes], data: bytes) -> None:
    """One message: its length, then its bytes."""
    stream.write(_LENGTH.pack(len(data)) + data)
    stream.flush()


def receive(stream: IO[bytes]) -> bytes | None:
    """The next message, or ``None`` at the end of the stream."""
    head = stream.read(_LENGTH.size)
    if len(head) < _LENGTH.size:
        return None
    (size,) = _LENGTH.unpack(head)
    data = stream.read(size)
    return data if len(data) == size else None


class Figures:
    """Draws each figure in this process, when asked."""

    def draw(self, figure: str, path: Path, *args: Any) -> None:
        draw(figure, path, *args)

    def wait(self) -> None:
        """Every figure asked for is written (raises the first failure)."""

    def close(self) -> None:
        """Stop drawing (figures not yet written are dropped)."""

    def __enter__(self) -> Figures:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Worker:
    def __init__(self) -> None:
        import lapsim

        env = dict(os.environ)
        here = str(Path(lapsim.__file__).resolve().parents[1])  # this lapsim, not another
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (here, env.get("PYTHONPATH"))))
        self.process = subprocess.Popen(
            [sys.executable, "-m", "lapsim.cli.figure_worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            start_new_session=True,
        )
        self.jobs: list[tuple[Any, ...]] = []  # sent, not yet answered
        self.used = False  # a figure was sent to it

    def submit(self, job: tuple[Any, ...], data: bytes) -> bool:
        try:
            assert self.process.stdin is not None
            send(self.process.stdin, data)
        except OSError:  # the worker is gone
            return False
        self.jobs.append(job)
        self.used = True
        return True

    def answers(self) -> Iterator[tuple[tuple[Any, ...], BaseException | bool | None]]:
        """Each job sent and its outcome: ``None`` (done), the exception it raised, or
        ``False`` (the worker died before answering)."""
        jobs, self.jobs = self.jobs, []
        assert self.process.stdout is not None
        for job in jobs:
            reply = receive(self.process.stdout)
            yield job, (False if reply is None else pickle.loads(reply))

    def close(self) -> None:
        try:
            if self.process.stdin is not None:
                self.process.stdin.close()
        except OSError:
            pass
        if not self.used:  # nothing to draw (a command that failed): no need to wait for its
            self.process.kill()  # start-up (importing matplotlib); it has written nothing
        try:
            self.process.wait(timeout=CLOSE_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()


class WorkerFigures(Figures):
    """Draws the figures in :data:`WORKERS` processes started now (see the module's text)."""

    def __init__(self, workers: int = WORKERS) -> None:
        self._workers = [_Worker() for _ in range(workers)]
        self._next = 0

    def draw(self, figure: str, path: Path, *args: Any) -> None:
        job = (figure, path, *args)
        try:
            data = pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, TypeError, AttributeError):
            draw(*job)  # what cannot travel is drawn here
            return
        for _ in range(len(self._workers)):
            worker = self._workers[self._next % len(self._workers)]
            self._next += 1
            if worker.submit(job, data):
                return
        draw(*job)

    def wait(self) -> None:
        failure: BaseException | None = None
        for worker in self._workers:
            for job, outcome in worker.answers():
                if outcome is False:
                    draw(*job)
                elif isinstance(outcome, BaseException) and failure is None:
                    failure = outcome
        if failure is not None:
            raise failure

    def close(self) -> None:
        for worker in self._workers:
            worker.close()


#: Whether commands may start worker processes: set by :func:`lapsim.cli.entry.main` when
#: lapsim is the whole process (the ``lapsim`` script); in-process callers (tests, scripts
#: calling the command line) draw in their own process.
workers_allowed = False


@contextmanager
def started(plots: bool) -> Iterator[Figures | None]:
    """What draws a command's figures, stopped on exit: ``None`` without plots, else worker
    processes if :data:`workers_allowed`, else this process."""
    if not plots:
        yield None
        return
    with WorkerFigures() if workers_allowed else Figures() as drawer:
        yield drawer
