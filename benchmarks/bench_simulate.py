"""Benchmark: one lap of Monza at 1 m for every bundled car, against a bare compiled point mass.

Run with ``make bench`` (or ``python benchmarks/bench_simulate.py [--versus SRC ...]``).
Prints figures; asserts nothing. The machines are noisy, so every figure is the best of
several repeats, and each lap is timed alternately with a baseline measured in the same run:
a bare compiled point-mass profile of the same points (friction circle, one acceleration
limit, no powertrain; :func:`point_mass_profile`, compiled with numba), and its ratio to the
baseline is the figure that carries over between machines. The target (issue 18): every
bundled car's ``simulate_lap`` within 5x the baseline, with gears, shifts, lags, load transfer
and suspension travel.

``--versus SRC`` runs the same measurement with ``PYTHONPATH=SRC`` (the ``src`` folder of
another checkout, e.g. an earlier commit: ``git worktree add /tmp/old <commit>``) in a
subprocess, after this checkout's, and prints both; the older checkouts' laps take
``lapsim.simulate_lap(track, car)`` as well.

Also printed: the time to pack a car (:func:`lapsim.vehicle.params.pack_vehicle`, which
builds its limit envelope since issue 18; paid once per car, ``simulate_lap`` caches it per
car object), and what the first call costs in a fresh process.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

CARS = ("subaru-wrx-sti-2010", "fsae", "formula", "tum-research-car")


def point_mass_profile(curvature, seg, mu, g, a_max, v_cap):
    """A bare quasi-steady point-mass lap (baseline only): the bound sqrt(mu g / |kappa|), a
    braking pass and a driving pass on the friction circle, one acceleration limit. [s]"""
    n = curvature.shape[0]
    bound = curvature.copy()
    for i in range(n):
        k = abs(curvature[i])
        bound[i] = min(v_cap, math.sqrt(mu * g / k)) if k > 1e-9 else v_cap
    back = bound.copy()
    for i in range(n - 2, -1, -1):
        v = back[i + 1]
        r = v * v * abs(curvature[i + 1]) / (mu * g)
        e = math.sqrt(max(0.0, 1.0 - r * r))
        back[i] = min(back[i], math.sqrt(v * v + 2.0 * e * mu * g * seg[i]))
    v = back[0]
    t = 0.0
    for i in range(n - 1):
        r = v * v * abs(curvature[i]) / (mu * g)
        e = math.sqrt(max(0.0, 1.0 - r * r))
        v_next = min(math.sqrt(v * v + 2.0 * min(e * mu * g, a_max) * seg[i]), back[i + 1])
        t += 2.0 * seg[i] / (v + v_next)
        v = v_next
    return t


def _best(f, number: int, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            f()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def measure(rounds: int) -> dict:
    """Each car's lap, kernel and envelope times and their ratios to the baseline."""
    import numpy as np
    from numba import njit

    import lapsim
    from lapsim.vehicle.params import pack_vehicle

    baseline = njit(point_mass_profile)
    track = lapsim.load_track("Monza", step=1.0)
    path = track.centerline
    curvature = np.ascontiguousarray(path.curvature, dtype=float)
    seg = np.ascontiguousarray(path.segment_length, dtype=float)
    baseline(curvature, seg, 1.2, 9.80665, 9.0, 80.0)
    out: dict = {"points": int(len(curvature)), "cars": {}}
    for name in CARS:
        car = lapsim.load_vehicle(name)
        lap = lapsim.simulate_lap(track, car)  # compiles and caches the packed car
        base, laps = [], []
        for _ in range(rounds):  # interleaved: the machine's load hits both alike
            base.append(_best(lambda: baseline(curvature, seg, 1.2, 9.80665, 9.0, 80.0), 30, 3))
            laps.append(_best(lambda car=car: lapsim.simulate_lap(track, car), 5, 3))
        ratio = min(lap_ / base_ for lap_, base_ in zip(laps, base, strict=True))
        figures = {
            "lap_time_s": float(lap.lap_time),
            "simulate_lap_ms": 1e3 * min(laps),
            "baseline_ms": 1e3 * min(base),
            "ratio": ratio,
        }
        figures["pack_ms"] = 1e3 * _best(lambda car=car: pack_vehicle(car), 3, 3)
        out["cars"][name] = figures
    return out


def first_call_cost(env=None) -> str:
    code = (
        "import time; t0 = time.perf_counter(); import lapsim; t1 = time.perf_counter();"
        "tr = lapsim.load_track('Monza', step=1.0);"
        "car = lapsim.load_vehicle('subaru-wrx-sti-2010');"
        "t2 = time.perf_counter(); lap = lapsim.simulate_lap(tr, car); t3 = time.perf_counter();"
        "print(f'{t1-t0:.3f} {t2-t1:.3f} {t3-t2:.3f}')"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    imp, load, first = (float(v) for v in run.stdout.split())
    return (
        f"first call in a fresh process: import lapsim {imp * 1e3:.0f} ms, load Monza@1m + car "
        f"{load * 1e3:.0f} ms, first simulate_lap {first * 1e3:.0f} ms (numba cache warm)"
    )


def _print(label: str, result: dict) -> None:
    print(f"{label}: Monza at 1 m, {result['points']} points")
    for name, f in result["cars"].items():
        pack = f" | pack_vehicle {f['pack_ms']:.2f} ms"
        print(
            f"  {name:22s} lap {f['lap_time_s']:8.3f} s | simulate_lap {f['simulate_lap_ms']:7.3f}"
            f" ms | baseline {f['baseline_ms']:.3f} ms | {f['ratio']:5.1f}x the baseline{pack}"
        )
    worst = max(f["ratio"] for f in result["cars"].values())
    print(f"  worst {worst:.1f}x the baseline (target: 5x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--versus", action="append", default=[], metavar="SRC")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    result = measure(args.rounds)
    if args.json:
        print(json.dumps(result))
        return
    _print("this checkout", result)
    print(first_call_cost())
    for src in args.versus:
        env = dict(os.environ, PYTHONPATH=src)
        run = subprocess.run(
            [sys.executable, __file__, "--json", "--rounds", str(args.rounds)],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        _print(src, json.loads(run.stdout.splitlines()[-1]))


if __name__ == "__main__":
    main()
