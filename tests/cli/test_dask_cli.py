"""Studies on a real Dask cluster: a scheduler and two single-thread workers started on
loopback with the venv's ``dask scheduler`` / ``dask worker`` commands, as a user would.

``lapsim sweep --scheduler`` gives the local run's table and ``setup tire-pressure
--scheduler`` its optimum; an unreachable scheduler is a one-line error; a task that kills its
worker is a failed point and the others are kept. If the cluster cannot start, these tests
fail (they are never skipped).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lapsim.studies import engine
from tests.cli.dask_tasks import slow_square, square_or_die
from tests.cli.test_cli import run_inprocess

#: Seconds for the cluster to come up (the workers import distributed).
START_TIMEOUT = 90.0


def _dask_command() -> str:
    """The ``dask`` command of this venv (beside its python)."""
    command = Path(sys.executable).with_name("dask")
    assert command.is_file(), f"no dask command beside {sys.executable}: is distributed installed?"
    return str(command)


def _stop(proc: subprocess.Popen) -> None:
    """End a cluster process: SIGTERM (a nanny ends its workers), then SIGKILL if it hangs."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=30)


@contextlib.contextmanager
def _cluster(folder: Path, workers: int = 2, warm: bool = True):
    """A Dask scheduler on loopback with ``workers`` workers x 1 thread:
    ``(address, scheduler process)``. Stopped on leaving."""
    address_file = folder / "scheduler.json"
    dask = _dask_command()
    logs = {name: open(folder / f"{name}.log", "w") for name in ("scheduler", "workers")}  # noqa: SIM115
    procs: list[subprocess.Popen] = []
    # the tests' own tasks are functions of tests.cli modules, pickled by reference: the
    # workers import them from the checkout
    root = str(Path(__file__).resolve().parents[2])
    path = os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))
    # a task that kills its worker is given up at the first death (Dask's default retries it
    # on 3 more, and each restarted worker takes seconds to import lapsim again)
    env = {**os.environ, "PYTHONPATH": path, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}

    def started(what: str) -> str:
        return f"{what} (logs in {folder}): " + " | ".join(
            (folder / f"{name}.log").read_text()[-2000:] for name in logs
        )

    try:
        procs.append(
            subprocess.Popen(
                [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
                + ["--scheduler-file", str(address_file)],
                cwd=folder,
                env=env,
                stdout=logs["scheduler"],
                stderr=subprocess.STDOUT,
            )
        )
        ends = time.monotonic() + START_TIMEOUT
        address = None
        while address is None:
            assert time.monotonic() < ends, started("the Dask scheduler did not start")
            assert procs[0].poll() is None, started("the Dask scheduler ended")
            try:
                address = json.loads(address_file.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.1)
        procs.append(
            subprocess.Popen(
                [dask, "worker", "--scheduler-file", str(address_file), "--host", "127.0.0.1"]
                + ["--nworkers", str(workers), "--nthreads", "1", "--no-dashboard"]
                + ["--local-directory", str(folder / "work"), "--memory-limit", "0"],
                cwd=folder,
                env=env,
                stdout=logs["workers"],
                stderr=subprocess.STDOUT,
            )
        )
        from distributed import Client

        with Client(address, timeout=30, set_as_default=False) as client:
            try:
                client.wait_for_workers(workers, timeout=START_TIMEOUT)
            except TimeoutError:
                raise AssertionError(started("the Dask workers did not start")) from None
            if warm:  # each worker imports lapsim and loads its compiled kernels once, here
                client.run(_import_lapsim)
        yield address, procs[0]
    finally:
        for proc in reversed(procs):
            _stop(proc)
        for log in logs.values():
            log.close()


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """The address of a Dask scheduler on loopback with 2 workers x 1 thread."""
    with _cluster(tmp_path_factory.mktemp("dask")) as (address, _):
        yield address


def _import_lapsim() -> None:
    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle
    from lapsim.simulate.lap import simulate_lap

    simulate_lap(load_track("small_track"), load_vehicle("subaru-wrx-sti-2010"))


SWEEP = [
    "sweep",
    "--track",
    "small_track",
    "--car",
    "subaru-wrx-sti-2010",
    "--param",
    "engine.rev_limit=5800rpm:7000rpm:300rpm",
    "--param",
    "tire.pressure=20psi:35psi:5psi",
    "--no-plots",
]


def test_a_sweep_on_the_cluster_equals_the_local_sweep(monkeypatch, capsys, tmp_path, scheduler):
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    code, _, err = run_inprocess(monkeypatch, capsys, *SWEEP, "--out", str(local))
    assert code == 0, err
    code, _, err = run_inprocess(
        monkeypatch, capsys, *SWEEP, "--scheduler", scheduler, "--out", str(cluster)
    )
    assert code == 0, err
    assert (cluster / "sweep.csv").read_bytes() == (local / "sweep.csv").read_bytes()
    summary = json.loads((cluster / "summary.json").read_text())
    assert summary == json.loads((local / "summary.json").read_text())
    assert summary["points_run"] == 20 and summary["points_failed"] == 4  # failed points kept


def test_setup_tire_pressure_on_the_cluster_finds_the_local_optimum(
    monkeypatch, capsys, tmp_path, scheduler
):
    args = ["setup", "tire-pressure", "--track", "small_track", "--car", "subaru-wrx-sti-2010"]
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    code, _, err = run_inprocess(
        monkeypatch, capsys, *args, "--workers", "2", "--no-plots", "--out", str(local)
    )
    assert code == 0, err
    code, _, err = run_inprocess(
        monkeypatch, capsys, *args, "--scheduler", scheduler, "--no-plots", "--out", str(cluster)
    )
    assert code == 0, err
    mine = json.loads((cluster / "summary.json").read_text())
    theirs = json.loads((local / "summary.json").read_text())
    assert mine["status"] == "converged" and mine["optimum"] == theirs["optimum"]
    assert mine == theirs
    for name in ("evaluations.csv", "car.toml", "lap.csv"):
        assert (cluster / name).read_bytes() == (local / name).read_bytes(), name


@pytest.mark.parametrize(
    "args",
    [
        ["setup", "springs", "--grid", "3", "--guesses", "220lbf/in:185lbf/in"],
        ["setup", "tire-pressure", "--set", "tire.pressure_rear=30psi", "--guesses", "26psi"],
    ],
    ids=["springs", "per-axle pressures"],
)
def test_the_other_setup_studies_on_the_cluster_equal_the_local_run(
    monkeypatch, capsys, tmp_path, scheduler, args
):
    car = ["--track", "small_track", "--car", "subaru-wrx-sti-2010", "--no-plots"]
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    code, _, err = run_inprocess(monkeypatch, capsys, *args, *car, "--out", str(local))
    assert code == 0, err
    code, _, err = run_inprocess(
        monkeypatch, capsys, *args, *car, "--scheduler", scheduler, "--out", str(cluster)
    )
    assert code == 0, err
    mine = json.loads((cluster / "summary.json").read_text())
    assert mine["status"] == "converged", mine["message"]
    assert mine == json.loads((local / "summary.json").read_text())
    for name in ("evaluations.csv", "car.toml", "lap.csv"):
        assert (cluster / name).read_bytes() == (local / name).read_bytes(), name


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("command", [SWEEP, ["setup", "tire-pressure", *SWEEP[1:5]]])
def test_an_unreachable_scheduler_is_a_one_line_error(monkeypatch, capsys, tmp_path, command):
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 0.5)
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    out = tmp_path / "x"
    started = time.monotonic()
    code, _, err = run_inprocess(
        monkeypatch, capsys, *command, "--scheduler", address, "--out", str(out)
    )
    assert code != 0
    assert time.monotonic() - started < 30
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert f"--scheduler {address}: cannot reach a Dask scheduler there" in lines[0]
    assert not out.exists() and not list(tmp_path.iterdir())


def test_workers_and_scheduler_together_are_refused(monkeypatch, capsys, tmp_path):
    code, _, err = run_inprocess(
        monkeypatch,
        capsys,
        *SWEEP,
        "--workers",
        "2",
        "--scheduler",
        "tcp://127.0.0.1:8786",
        "--out",
        str(tmp_path / "x"),
    )
    assert code != 0 and "give one or the other" in err


def test_a_task_that_kills_its_worker_is_lost_and_the_others_kept(monkeypatch, scheduler):
    # (last in the module: it makes the nannies restart their workers)
    results, status = engine.run_tasks(
        square_or_die,
        8,
        scheduler=scheduler,
        skip={5},
        on_lost=lambda index, message: message,
    )
    assert status == "complete"
    lost = results[2]
    assert isinstance(lost, str) and "task 3 was lost: the Dask workers running it died" in lost
    assert results[:2] == [0, 1] and results[3:5] == [9, 16] and results[6:] == [36, 49]
    assert results[5] is None
    monkeypatch.setattr(engine, "LOST_RETRIES", 0)
    with pytest.raises(engine.TaskLost, match="task 3 was lost") as info:
        engine.run_tasks(square_or_die, 3, scheduler=scheduler, skip={0, 1})
    assert info.value.results == [None, None, None]
    # a task's own error is raised as it is
    with pytest.raises(ValueError, match="not a task's way"):
        engine.run_tasks(square_or_die, 8, scheduler=scheduler, skip={2})


def test_a_scheduler_that_goes_away_ends_the_run_with_what_arrived(tmp_path):
    with _cluster(tmp_path, workers=1, warm=False) as (address, scheduler_process):

        def progress(done: int, total: int) -> None:
            if done == 5:
                scheduler_process.kill()

        started = time.monotonic()
        with pytest.raises(engine.ClusterLost, match="lost the connection to the Dask sched"):
            engine.run_tasks(slow_square, 200, scheduler=address, progress=progress)
        assert time.monotonic() - started < engine.LOST_AFTER + 20  # no hang
        scheduler_process.wait(timeout=30)


def test_a_sweep_whose_cluster_goes_away_saves_its_rows(monkeypatch, capsys, tmp_path):
    real = engine.run_tasks

    def lost_after_five(task, count, **options):  # the engine as the cluster goes away
        results, _ = real(task, count, workers=1, skip=set(range(5, count)))
        for index in range(5):
            options["on_result"](index, results[index])
        raise engine.ClusterLost("--scheduler tcp://x:1: lost the connection", results)

    monkeypatch.setattr(engine, "run_tasks", lost_after_five)
    out = tmp_path / "sweep"
    code, _, err = run_inprocess(monkeypatch, capsys, *SWEEP, "--out", str(out))
    assert code not in (0, 130) and "Traceback" not in err
    assert "lost the connection: the 5 points run are saved" in err and "--resume" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["points_run"] == 5
    monkeypatch.setattr(engine, "run_tasks", real)
    code, _, err = run_inprocess(monkeypatch, capsys, *SWEEP, "--resume", "--out", str(out))
    assert code == 0, err
    assert json.loads((out / "summary.json").read_text())["points_run"] == 20
