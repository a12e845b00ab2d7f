"""Benchmark: the ``gates`` racing-line method.

Run with ``python benchmarks/bench_gates.py [--quick]``. Prints figures; asserts nothing.

1. Cost of one lap-time gradient (adjoint) against one lap simulation and against a
   brute-force finite-difference sweep over the design gates, and the gradient's agreement
   with central differences (h = 1e-5 in lambda).
2. ``gates`` with every start on fsg ("fsae" car) and on a ~5 km circuit (Monza, "formula"
   car), once with one worker (the starts one after the other) and once in parallel (default
   workers, one thread per start up to the number of CPUs), in the same run: wall-clock times
   and their ratio, CPU time, whether both give the same minima and lap times, and the time,
   iterations, status and lap time of every start against the centerline and the
   minimum-curvature line. Silverstone in parallel only. ``--quick``: fsg only.
   ``--workers=N`` (or ``N,M``): the parallel runs with N (and M) workers instead.

Times are the best of several repeats for the microbenchmarks and single runs for the solves
(the machines are noisy: the CPU time other processes used during each solve is printed, from
``/proc/stat`` where there is one).
"""

from __future__ import annotations

import os
import sys
import time
import timeit


def gradient_cost(track_name: str, car_name: str, gate_step: float) -> None:
    import numpy as np

    import lapsim
    from lapsim.optimize.common import offset_to_lambda
    from lapsim.optimize.gates import design_gates
    from lapsim.optimize.gates import spline as gg
    from lapsim.simulate.lap import packed

    track, car = lapsim.load_track(track_name), lapsim.load_vehicle(car_name)
    pv = packed(car)
    gates = design_gates(track, gate_step)
    lam = offset_to_lambda(track, np.zeros(len(track)))[gates]
    spline = gg.build_spline(track, gates, lam)
    gg.lap_time_gradient(spline, pv, lam)  # warm-up (numba)
    path = track.line(offset_to_lambda(track, np.zeros(len(track))))
    reps = 20
    sim = min(timeit.repeat(lambda: lapsim.simulate_lap(path, car), number=reps, repeat=5)) / reps
    obj = min(timeit.repeat(lambda: gg.lap_time(spline, pv, lam), number=reps, repeat=5)) / reps
    grad_t = (
        min(timeit.repeat(lambda: gg.lap_time_gradient(spline, pv, lam), number=reps, repeat=5))
        / reps
    )
    build = min(timeit.repeat(lambda: gg.build_spline(track, gates, lam), number=3, repeat=3)) / 3
    m = spline.size
    started = time.perf_counter()
    base = gg.lap_time(spline, pv, lam)
    for k in range(m):
        e = np.zeros(m)
        e[k] = 1e-5
        gg.lap_time(spline, pv, lam + e)
    forward_sweep = time.perf_counter() - started
    _, grad, info = gg.lap_time_gradient(spline, pv, lam)
    eye = np.eye(m)
    fd = np.array(
        [
            (gg.lap_time(spline, pv, lam + 1e-5 * e) - gg.lap_time(spline, pv, lam - 1e-5 * e))
            / 2e-5
            for e in eye
        ]
    )
    cosine = grad @ fd / (np.linalg.norm(grad) * np.linalg.norm(fd))
    print(
        f"{track_name} / {car_name}, {m} design gates every {gate_step:g} m, "
        f"{len(info.g_kappa)} samples (lap {base:.3f} s on the sampled spline):"
    )
    print(f"  simulate_lap on the track's line      {sim * 1e3:8.3f} ms")
    print(f"  objective (spline samples + kernel)   {obj * 1e3:8.3f} ms")
    print(
        f"  gradient (adjoint, lap time included) {grad_t * 1e3:8.3f} ms = {grad_t / sim:.1f} "
        f"simulate_lap = {grad_t / obj:.1f} objectives"
    )
    print(
        f"  forward-difference sweep ({m + 1} laps)  {forward_sweep * 1e3:8.1f} ms -> the adjoint "
        f"is {forward_sweep / grad_t:.0f}x cheaper (central: {2 * forward_sweep / grad_t:.0f}x)"
    )
    print(f"  spline set-up (once per start)        {build * 1e3:8.1f} ms")
    print(
        f"  vs central differences h=1e-5: cosine {cosine:.5f}, |g|/|fd| "
        f"{np.linalg.norm(grad) / np.linalg.norm(fd):.4f}, worst component error "
        f"{np.max(np.abs(grad - fd)) / np.max(np.abs(fd)):.2%} of the largest; replay error "
        f"{info.replay_error:.1e} m/s"
    )


def _cpu_busy() -> float | None:
    """CPU seconds all processes have spent busy since boot (Linux), else None."""
    try:
        with open("/proc/stat") as f:
            ticks = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    idle = ticks[3] + (ticks[4] if len(ticks) > 4 else 0)
    return (sum(ticks) - idle) / os.sysconf("SC_CLK_TCK")


def _timed_solve(track, car, workers):
    """One ``gates`` solve: (result, wall [s], this process's CPU [s], others' CPU [s] or None)."""
    from lapsim.optimize.gates import optimize_gates

    busy0, cpu0 = _cpu_busy(), os.times()
    started = time.perf_counter()
    res = optimize_gates(track, car, workers=workers)
    wall = time.perf_counter() - started
    busy1, cpu1 = _cpu_busy(), os.times()
    cpu = cpu1.user - cpu0.user + cpu1.system - cpu0.system
    others = None if busy0 is None or busy1 is None else max(busy1 - busy0 - cpu, 0.0)
    return res, wall, cpu, others


def _key(res):
    return [
        (m["start"], m["lap_time_s"], m["lam_fingerprint"], m["iterations"], m["status"])
        for m in res.extra["local_minima"]
    ]


def solve(track_name: str, car_name: str, parallel=(None,), serial: bool = True) -> None:
    """``gates`` with every start, serially (``workers=1``) and with each of ``parallel``."""
    import lapsim
    from lapsim.optimize.centerline import centerline
    from lapsim.optimize.mincurv import mincurv

    track, car = lapsim.load_track(track_name), lapsim.load_vehicle(car_name)
    base = centerline(track, car)
    mc = mincurv(track, car)
    runs = [(w, *_timed_solve(track, car, w)) for w in ((1,) if serial else ()) + tuple(parallel)]
    res = runs[-1][1]
    extra = res.extra
    print(
        f"{track_name} / {car_name} ({track.length / 1000:.2f} km, {extra['design_gates']} design "
        f"gates every {extra['gate_step_m']:g} m, {len(extra['local_minima'])} starts, "
        f"{os.cpu_count()} CPUs): gates {res.lap_time:.3f} s [{res.status}], "
        f"{extra['total_iterations']} iterations over all starts, {extra['lap_evaluations']} lap "
        f"evaluations ({extra['gradient_evaluations']} with gradient)"
    )
    for w, r, wall, cpu, others in runs:
        load = "" if others is None else f", other processes {others:.1f} s CPU"
        ratio = "" if not serial or w == 1 else f" -> {runs[0][2] / wall:.2f}x faster than serial"
        same = (
            ""
            if not serial or w == 1
            else (
                ", same minima and lap times"
                if _key(r) == _key(runs[0][1]) and r.lap_time == runs[0][1].lap_time
                else ", DIFFERENT minima or lap times"
            )
        )
        print(
            f"  workers={r.extra['workers']}: {wall:7.1f} s wall, {cpu:7.1f} s CPU{load}{ratio}"
            f"{same}"
        )
    print(
        f"  centerline {base.lap_time:.3f} s, mincurv {mc.lap_time:.3f} s [{mc.status}] -> gates "
        f"{res.lap_time - base.lap_time:+.3f} s vs centerline, {res.lap_time - mc.lap_time:+.3f} s "
        f"vs mincurv; best start {extra['start']}; model {extra['model_lap_time_s']:.3f} s"
    )
    times = {
        w: {m["start"]: m["solve_time_s"] for m in r.extra["local_minima"]} for w, r, *_ in runs
    }
    labels = "  ".join(f"time w={r.extra['workers']}" for _, r, *_ in runs)
    print(
        f"  start      start lap   minimum    model  iterations  {labels}  status      "
        "distinct  max offset to best"
    )
    for m in extra["local_minima"]:
        same = "yes" if m["distinct"] else f"= {m['same_as']}"
        spent = "  ".join(f"{times[w].get(m['start'], float('nan')):8.1f} s" for w, *_ in runs)
        print(
            f"  {m['start']:<9} {m['start_lap_time_s']:9.3f} {m['lap_time_s']:9.3f} "
            f"{m['model_lap_time_s']:8.3f} {m['iterations']:11d}  {spent}  {m['status']:<11} "
            f"{same:<9} {m['max_offset_to_best_m']:6.2f} m"
        )
    if res.status != "converged":
        print(f"  ({res.status}: {res.message})")


def main() -> None:
    args = sys.argv[1:]
    quick = "--quick" in args
    parallel: tuple = (None,)
    for arg in args:
        if arg.startswith("--workers="):
            parallel = tuple(int(w) for w in arg.partition("=")[2].split(","))
    print(f"cores: {os.cpu_count()}")
    gradient_cost("fsg", "fsae", 2.0)
    if not quick:
        gradient_cost("Monza", "formula", 10.0)
    solve("fsg", "fsae", parallel)
    if not quick:
        solve("Monza", "formula", parallel)
        solve("Silverstone", "formula", parallel, serial=False)


if __name__ == "__main__":
    main()
