"""Benchmark: the ``gates`` racing-line method.

Run with ``python benchmarks/bench_gates.py [--quick]``. Prints figures; asserts nothing.

1. Cost of one lap-time gradient (adjoint) against one lap simulation and against a
   brute-force finite-difference sweep over the design gates, and the gradient's agreement
   with central differences (h = 1e-5 in lambda).
2. ``gates`` with every start on a ~5 km circuit (Monza and Silverstone, "formula" car) and on
   fsg ("fsae" car): time to converge, iterations, the lap time of every start and every local
   minimum, against the centerline and the minimum-curvature line. ``--quick``: fsg only.

Times are the best of several repeats for the microbenchmarks and single runs for the solves
(the machines are noisy).
"""

from __future__ import annotations

import os
import sys
import time
import timeit


def gradient_cost(track_name: str, car_name: str, gate_step: float) -> None:
    import numpy as np

    import lapsim
    from lapsim.optimize import gates_gradient as gg
    from lapsim.optimize.common import offset_to_lambda
    from lapsim.optimize.gates import design_gates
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
    grad_t = min(timeit.repeat(lambda: gg.lap_time_gradient(spline, pv, lam), number=reps,
                               repeat=5)) / reps
    build = min(timeit.repeat(lambda: gg.build_spline(track, gates, lam), number=3, repeat=3)) / 3
    m = spline.size
    started = time.perf_counter()
    base = gg.lap_time(spline, pv, lam)
    for k in range(m):
        e = np.zeros(m)
        e[k] = 1e-5
        gg.lap_time(spline, pv, lam + e)
    forward_sweep = time.perf_counter() - started
    value, grad, info = gg.lap_time_gradient(spline, pv, lam)
    eye = np.eye(m)
    fd = np.array([(gg.lap_time(spline, pv, lam + 1e-5 * e) - gg.lap_time(spline, pv, lam - 1e-5 * e))
                   / 2e-5 for e in eye])
    cosine = grad @ fd / (np.linalg.norm(grad) * np.linalg.norm(fd))
    print(f"{track_name} / {car_name}, {m} design gates every {gate_step:g} m, "
          f"{len(info.g_kappa)} samples (lap {base:.3f} s on the sampled spline):")
    print(f"  simulate_lap on the track's line      {sim * 1e3:8.3f} ms")
    print(f"  objective (spline samples + kernel)   {obj * 1e3:8.3f} ms")
    print(f"  gradient (adjoint, lap time included) {grad_t * 1e3:8.3f} ms = {grad_t / sim:.1f} "
          f"simulate_lap = {grad_t / obj:.1f} objectives")
    print(f"  forward-difference sweep ({m + 1} laps)  {forward_sweep * 1e3:8.1f} ms -> the adjoint is "
          f"{forward_sweep / grad_t:.0f}x cheaper (central: {2 * forward_sweep / grad_t:.0f}x)")
    print(f"  spline set-up (once per start)        {build * 1e3:8.1f} ms")
    print(f"  vs central differences h=1e-5: cosine {cosine:.5f}, |g|/|fd| "
          f"{np.linalg.norm(grad) / np.linalg.norm(fd):.4f}, worst component error "
          f"{np.max(np.abs(grad - fd)) / np.max(np.abs(fd)):.2%} of the largest; replay error "
          f"{info.replay_error:.1e} m/s")


def solve(track_name: str, car_name: str) -> None:
    import lapsim
    from lapsim.optimize.api import centerline
    from lapsim.optimize.gates import optimize_gates
    from lapsim.optimize.qp import mincurv

    track, car = lapsim.load_track(track_name), lapsim.load_vehicle(car_name)
    base = centerline(track, car)
    mc = mincurv(track, car)
    started = time.perf_counter()
    res = optimize_gates(track, car)
    wall = time.perf_counter() - started
    extra = res.extra
    print(f"{track_name} / {car_name} ({track.length / 1000:.2f} km, {extra['design_gates']} design "
          f"gates every {extra['gate_step_m']:g} m): gates {res.lap_time:.3f} s [{res.status}] in "
          f"{wall:.1f} s, {extra['total_iterations']} iterations over all starts, "
          f"{extra['lap_evaluations']} lap evaluations ({extra['gradient_evaluations']} with "
          f"gradient)")
    print(f"  centerline {base.lap_time:.3f} s, mincurv {mc.lap_time:.3f} s [{mc.status}] -> gates "
          f"{res.lap_time - base.lap_time:+.3f} s vs centerline, {res.lap_time - mc.lap_time:+.3f} s "
          f"vs mincurv; best start {extra['start']}; model {extra['model_lap_time_s']:.3f} s")
    print("  start      start lap   minimum    model  iterations  status       distinct  "
          "max offset to best")
    for m in extra["local_minima"]:
        same = "yes" if m["distinct"] else f"= {m['same_as']}"
        print(f"  {m['start']:<9} {m['start_lap_time_s']:9.3f} {m['lap_time_s']:9.3f} "
              f"{m['model_lap_time_s']:8.3f} {m['iterations']:11d}  {m['status']:<12} {same:<9} "
              f"{m['max_offset_to_best_m']:6.2f} m")


def main() -> None:
    quick = "--quick" in sys.argv[1:]
    print(f"cores: {os.cpu_count()}")
    gradient_cost("fsg", "fsae", 2.0)
    if not quick:
        gradient_cost("Monza", "formula", 10.0)
    solve("fsg", "fsae")
    if not quick:
        solve("Monza", "formula")
        solve("Silverstone", "formula")


if __name__ == "__main__":
    main()
