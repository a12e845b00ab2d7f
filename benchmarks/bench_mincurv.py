"""Benchmark: the minimum-curvature and shortest-path lines (lapsim.optimize.mincurv,
lapsim.optimize.shortest).

Prints figures; asserts nothing. For Silverstone (5.9 km) and berlin_2018 (2.3 km) with the
formula car and modena_2019 (2.0 km) with the TUM research car, all at a 3 m step: the
wall-clock time of ``mincurv`` in all (QP set-up, every
re-linearization, the lap simulation of each iteration and of the result; imports excluded)
and of ``shortest``, each the best of several repeats, and the lap times on the centerline,
the shortest path and the minimum-curvature line. Since the machines are noisy, every time is
also given as a ratio to two baselines measured in the same run on the same track: one
``simulate_lap`` on the centerline, and a plain dense ``numpy.linalg.solve`` of one
n-by-n system (n the number of gates). The import times of clarabel (``mincurv``'s QP
solver), of osqp (used by ``shortest`` only) and of lapsim's optimizer are measured separately
in a fresh process.

Target: mincurv on a 5 km circuit at a 3 m step in under 1 s in all.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import timeit

REPEATS = 5


def import_cost() -> None:
    code = (
        "import time; t0 = time.perf_counter(); import clarabel; t1 = time.perf_counter();"
        "import osqp; t2 = time.perf_counter();"
        "import lapsim.optimize.mincurv, lapsim.optimize.shortest, lapsim.optimize.api;"
        "t3 = time.perf_counter();"
        "print(f'{t1 - t0:.4f} {t2 - t1:.4f} {t3 - t2:.4f}')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    t_clarabel, t_osqp, t_lapsim = (float(v) for v in out.stdout.split())
    print(
        f"imports in a fresh process: clarabel {t_clarabel * 1e3:.0f} ms, osqp "
        f"{t_osqp * 1e3:.0f} ms; lapsim.optimize.mincurv + shortest + api "
        f"(numpy, scipy, the track and vehicle modules) {t_lapsim * 1e3:.0f} ms"
    )


def best(fn, repeats: int = REPEATS, number: int = 1) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeats)) / number


def best_run(fn, repeats: int = REPEATS):
    """``(seconds, result)`` of the fastest of ``repeats`` calls."""
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        runs.append((time.perf_counter() - t0, out))
    return min(runs, key=lambda run: run[0])


def bench_track(name: str, car_name: str) -> None:
    import numpy as np

    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle
    from lapsim.optimize.api import optimize_line
    from lapsim.simulate.lap import simulate_lap

    track, car = load_track(name, step=3.0), load_vehicle(car_name)
    n = len(track)
    optimize_line(track, car, "mincurv")  # warm-up (numba, caches)
    t_mincurv, res = best_run(lambda: optimize_line(track, car, "mincurv"))
    t_shortest, short = best_run(lambda: optimize_line(track, car, "shortest"))
    t_sim = best(lambda: simulate_lap(track, car), number=20)
    rng = np.random.default_rng(0)
    dense = rng.standard_normal((n, n)) + n * np.eye(n)
    rhs = rng.standard_normal(n)
    t_dense = best(lambda: np.linalg.solve(dense, rhs))

    center = optimize_line(track, car, "centerline")
    per_iteration = res.extra["qp_time_s"] / max(res.iterations, 1)
    print(f"\n{name} @ 3 m: {n} gates, {track.length / 1000:.2f} km")
    print(
        f"  mincurv  {t_mincurv * 1e3:7.1f} ms in all  = {t_mincurv / t_sim:6.0f} x simulate_lap "
        f"({t_sim * 1e3:.2f} ms), {t_mincurv / t_dense:5.1f} x dense solve {n}x{n} "
        f"({t_dense * 1e3:.1f} ms)   [target < 1000 ms: {'met' if t_mincurv < 1.0 else 'MISSED'}]"
    )
    print(
        f"           {res.iterations} re-linearizations ({res.status}), "
        f"{res.extra['newton_iterations']} Clarabel iterations, QP set-up + solve "
        f"{res.extra['qp_time_s'] * 1e3:.0f} ms ({per_iteration * 1e3:.0f} ms per QP) in the "
        "fastest run; curvature error "
        f"{', '.join(f'{e:.1e}' for e in res.extra['curvature_error'])} 1/m"
    )
    print(
        f"  shortest {t_shortest * 1e3:7.1f} ms in all  = {t_shortest / t_sim:6.0f} x "
        f"simulate_lap, {t_shortest / t_dense:5.1f} x dense solve; {short.message}"
    )
    print(
        f"  lap times ({car_name}): centerline {center.lap_time:.3f} s, shortest "
        f"{short.lap_time:.3f} s, mincurv {res.lap_time:.3f} s "
        f"(per re-linearization: {', '.join(f'{t:.3f}' for t in res.history)})"
    )
    print(
        f"  line lengths: centerline {center.path.length:.1f} m, shortest "
        f"{short.path.length:.1f} m, mincurv {res.path.length:.1f} m; RMS curvature of mincurv "
        f"{res.extra['curvature_rms_1pm'] * 1e3:.2f} 1/km"
    )


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; best of {REPEATS}")
    import_cost()
    for name, car_name in (
        ("Silverstone", "formula"),
        ("berlin_2018", "formula"),
        ("modena_2019", "tum-research-car"),
    ):
        bench_track(name, car_name)


if __name__ == "__main__":
    main()
