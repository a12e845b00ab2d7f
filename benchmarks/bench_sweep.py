"""Benchmark: a 1000-point design sweep on Monza with the STI, on a fixed line, schedules shared.

Run with ``python benchmarks/bench_sweep.py [--dask]``. Prints figures; asserts nothing.

A 40 x 25 grid (tyre pressure 17-34.55 psi x mass 1450-1690 kg) on Monza (5.8 km at 2 m) with
the STI on its minimum-curvature line (optimized once before the clock starts, as ``lapsim
sweep`` does; its time is printed apart), the gear schedules shared between neighbours as
``lapsim sweep`` shares them (:mod:`lapsim.studies.sweep_rounds`), on 1 and 2 local threads.
Beside it, in the same run: one lap's time (the whole lap simulation, and the kernel alone on
a given schedule, as the sharing rounds drive it), the laps each point took, and what the
sweep costs beyond its laps (building and validating each point's car, packing it with its
limit envelope, each own lap's result table, the engine, the rounds' bookkeeping), per point,
with the time of packing one car apart; then the total projected for a lap of
1.5 ms (the kernel's target) with these laps per point and this cost. The times are CPU times
of the process where they are compared (other jobs on a shared machine are not counted), and
wall-clock for the sweeps as run. Target (issue 18): under 10 s on 2 cores.

``--dask`` adds the issue-10 comparison: a 10 x 10 grid through a Dask cluster that the script
starts on loopback (``dask scheduler`` and ``dask worker --nworkers 2 --nthreads 1``, the
venv's commands, warmed first), against the same grid on 2 local threads.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.engine import run_tasks
from lapsim.studies.line import study_line
from lapsim.studies.parameters import with_values
from lapsim.studies.schedules import drive
from lapsim.studies.sweep import parse_axis, plan, run_sweep
from lapsim.vehicle.params import pack_vehicle

CAR = "subaru-wrx-sti-2010"
AXES = ("tire.pressure=17psi:34.55psi:0.45psi", "mass=1450kg:1690kg:10kg")  # 40 x 25
DASK_AXES = ("tire.pressure=17psi:35psi:2psi", "mass=1450kg:1720kg:30kg")  # 10 x 10
#: The kernel's target lap time on Monza at this step, for the projection. [s]
TARGET_LAP = 1.5e-3


def _best_of(fn, repeats: int = 5, number: int = 5, clock=time.process_time) -> float:
    """The least mean time of ``number`` calls over ``repeats`` tries, by ``clock`` (the
    process's CPU time by default: what other jobs on the machine take is not counted). [s]"""
    best = float("inf")
    for _ in range(repeats):
        started = clock()
        for _ in range(number):
            fn()
        best = min(best, (clock() - started) / number)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dask", action="store_true", help="also the Dask comparison")
    args = parser.parse_args()
    car = load_vehicle(CAR)
    monza = load_track("Monza")
    started = time.perf_counter()
    line = study_line(monza, car)  # the mincurv line of the car as it is
    line_time = time.perf_counter() - started
    axes = [parse_axis(a) for a in AXES]
    points = plan(axes)
    lap = simulate_lap(line.path, car)  # compiled and warm
    gears = np.array(lap.gear, dtype=np.int8)
    t_lap = _best_of(lambda: simulate_lap(line.path, car))
    t_drive = _best_of(lambda: drive(line.path, car, gears))
    params = [a.param for a in axes]
    t_car = _best_of(lambda: with_values(car, list(zip(params, points[7], strict=True))), 3, 50)
    t_pack = _best_of(lambda: pack_vehicle(car), 3, 5)  # once a point: the rounds keep it
    t_engine = _best_of(lambda: run_tasks(lambda i: i, 1000, workers=2), 3, 1) / 1000
    print(
        f"Monza / {car.name} on the mincurv line ({line_time:.2f} s to optimize, once): "
        f"{len(points)} points; CPU time of one lap {t_lap * 1e3:.2f} ms (the kernel alone on "
        f"a schedule {t_drive * 1e3:.2f} ms), of a point's car {t_car * 1e3:.2f} ms, of "
        f"packing it (its limit envelope) {t_pack * 1e3:.2f} ms, of the engine "
        f"{t_engine * 1e3:.3f} ms a task (best of 3-5 repeats each)"
    )
    for workers in (1, 2):
        started, cpu = time.perf_counter(), time.process_time()
        result = run_sweep(monza, car, axes, points, line=line, workers=workers)
        took, cpu = time.perf_counter() - started, time.process_time() - cpu
        s = result.sharing
        ok = len(result.done) - len(result.failed)
        own_laps, shared_laps = ok + 1, s["laps"]  # the baseline's lap too
        laps_time = own_laps * t_lap + shared_laps * t_drive
        overhead = (cpu - laps_time) / len(points)
        print(
            f"  {workers} thread{'s' * (workers > 1)}: {took:.2f} s ({cpu:.2f} s of CPU); "
            f"{s['laps_per_point']:.2f} laps a point ({own_laps} own, {shared_laps} shared, "
            f"{s['rounds']} rounds, {s['points_on_other_schedules']} points on another's "
            f"schedule, {s['refused']} refused); the laps {laps_time:.2f} s of CPU, the rest "
            f"{overhead * 1e3:+.2f} ms a point"
        )
        if workers == 1:
            rest = overhead
    kernel_share = t_drive / t_lap
    per_point = s["laps_per_point"] * TARGET_LAP / 2 + rest
    print(
        f"  projected with a {TARGET_LAP * 1e3:.1f} ms lap (kernel {kernel_share:.0%} of "
        f"today's lap) on 2 idle cores: {len(points) * per_point:.2f} s = {len(points)} x "
        f"({s['laps_per_point']:.2f} laps x {TARGET_LAP * 1e3:.1f} ms / 2 cores + "
        f"{rest * 1e3:.2f} ms a point beyond the laps, counted as if it ran on one core); best "
        f"{result.best()['lap_time_s']:.3f} s"
    )
    if args.dask:
        _dask(monza, car, line, t_lap)


def _dask(monza, car, line, t_lap: float) -> None:
    axes = [parse_axis(a) for a in DASK_AXES]
    points = plan(axes)
    took, results = {}, {}
    started = time.perf_counter()
    results["2"] = run_sweep(monza, car, axes, points, line=line, workers=2)
    took["2"] = time.perf_counter() - started
    with tempfile.TemporaryDirectory(prefix="bench-sweep-dask-") as tmp:
        address, procs = _cluster(Path(tmp))
        try:  # the first run sends the task (track, line and car) to the workers
            for name in ("dask first", "dask"):
                started = time.perf_counter()
                results[name] = run_sweep(monza, car, axes, points, line=line, scheduler=address)
                took[name] = time.perf_counter() - started
        finally:
            _stop(procs)
    for name, label in {"2": "2 threads", "dask first": "Dask 1st", "dask": "Dask 2nd"}.items():
        t = took[name]
        print(
            f"  {len(points)} points, {label:10s}: {t:.2f} s = {t / t_lap:.0f} laps' time "
            f"({t / len(points) * 1e3:.1f} ms a point)"
        )
    extra = (took["dask"] - took["2"]) / len(points)
    same = results["dask"].table() == results["2"].table()
    print(
        f"  Dask overhead: {extra * 1e3:+.1f} ms a point against 2 local threads "
        f"({took['dask'] / took['2']:.2f} x their time); table "
        f"{'equal to' if same else 'DIFFERENT from'} the local one"
    )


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


if __name__ == "__main__":
    main()
