"""Benchmark: a 100-point design sweep on a 5 km circuit, on one thread, on two, and on a
local Dask cluster.

Run with ``python benchmarks/bench_sweep.py``. Prints figures; asserts nothing. A 10 x 10 grid
(tyre pressure 17-35 psi x mass 1450-1720 kg) on Monza (5.8 km) with the STI and the track's
reference line, with 1 and 2 worker threads, beside the time of one lap in the same run (the
ratios are what to compare across machines). Then the same sweep through a Dask cluster that
the script starts on loopback (``dask scheduler`` and ``dask worker --nworkers 2 --nthreads
1``, the venv's commands), its workers warmed first (lapsim imported, kernels loaded), and its
overhead per point against the local 2-thread run (from its second sweep: the first also
includes the workers' first Monza lap). Target (issue 10): under 5 s on 2 local
cores.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.sweep import parse_axis, plan, run_sweep

CAR = "subaru-wrx-sti-2010"
AXES = ("tire.pressure=17psi:35psi:2psi", "mass=1450kg:1720kg:30kg")


def _warm() -> None:
    """What a worker runs first: lapsim imported and its kernels loaded."""
    simulate_lap(load_track("small_track"), load_vehicle(CAR))


def _cluster(folder: Path) -> tuple[str, list[subprocess.Popen]]:
    """A scheduler and 2 single-thread workers on loopback; their address and processes."""
    dask = str(Path(sys.executable).with_name("dask"))
    address_file = folder / "scheduler.json"
    log = open(folder / "cluster.log", "w")  # noqa: SIM115 - closed with the processes
    common = {"cwd": folder, "stdout": log, "stderr": subprocess.STDOUT}
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
            + ["--scheduler-file", str(address_file)],
            **common,
        )
    ]
    try:  # a cluster that fails to start is stopped, not left running
        ends = time.monotonic() + 60
        while not address_file.exists():
            if time.monotonic() > ends or procs[0].poll() is not None:
                raise SystemExit(f"the Dask scheduler did not start: see {folder / 'cluster.log'}")
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(address_file.read_text())["address"]
        procs.append(
            subprocess.Popen(
                [dask, "worker", "--scheduler-file", str(address_file), "--host", "127.0.0.1"]
                + ["--nworkers", "2", "--nthreads", "1", "--no-dashboard", "--memory-limit", "0"]
                + ["--local-directory", str(folder / "work")],
                **common,
            )
        )
        from distributed import Client

        with Client(address, timeout=30, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=60)
            client.run(_warm)
    except BaseException:
        _stop(procs)
        raise
    return address, procs


def _stop(procs: list[subprocess.Popen]) -> None:
    for proc in reversed(procs):
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main() -> None:
    car = load_vehicle(CAR)
    monza = load_track("Monza")
    axes = [parse_axis(a) for a in AXES]
    points = plan(axes)
    simulate_lap(monza, car)  # compiled and warm
    started = time.perf_counter()
    for _ in range(5):
        simulate_lap(monza, car)
    lap = (time.perf_counter() - started) / 5
    print(f"Monza / {car.name}: {len(points)} points, one lap {lap * 1e3:.1f} ms")
    took: dict[str, float] = {}
    results = {}
    for workers in (1, 2):
        started = time.perf_counter()
        result = run_sweep(monza, car, axes, points, workers=workers)
        took[f"{workers}"] = time.perf_counter() - started
        results[f"{workers}"] = result
    with tempfile.TemporaryDirectory(prefix="bench-sweep-dask-") as tmp:
        address, procs = _cluster(Path(tmp))
        try:  # the first run sends the task (track and car) to the workers; the second reuses
            for name in ("dask first", "dask"):  # nothing of the first but warm processes
                started = time.perf_counter()
                results[name] = run_sweep(monza, car, axes, points, scheduler=address)
                took[name] = time.perf_counter() - started
        finally:
            _stop(procs)
    labels = {"1": "1 thread", "2": "2 threads", "dask first": "Dask 1st", "dask": "Dask 2nd"}
    for name, label in labels.items():
        t, result = took[name], results[name]
        best = result.best()
        print(
            f"  {label:10s}: {t:.2f} s = {t / lap:.0f} laps' time ({t / len(points) * 1e3:.1f} "
            f"ms a point); best {best['lap_time_s']:.3f} s, {len(result.failed)} failed"
        )
    extra = (took["dask"] - took["2"]) / len(points)
    same = results["dask"].table() == results["2"].table()
    print(
        f"  Dask overhead: {extra * 1e3:+.1f} ms a point against 2 local threads "
        f"({took['dask'] / took['2']:.2f} x their time; {extra / lap:+.2f} laps a point); "
        f"table {'equal to' if same else 'DIFFERENT from'} the local one"
    )


if __name__ == "__main__":
    main()
