"""Benchmark: simulate_lap on Monza at 1 m and 5 m steps, and what the first call costs.

Run with ``make bench``. Prints figures; asserts nothing. Times are the best of several
repeats (the machines are noisy); each is also given as a ratio to a baseline measured in the
same run: a plain-Python point-mass speed profile (friction circle, no powertrain) on the same
path, which is what a straightforward Python lap simulator does per point.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
import timeit


def plain_python_profile(curvature, seg, mu=1.2, g=9.80665, a_max=9.0, v_cap=80.0):
    """Textbook quasi-steady-state point-mass profile in pure Python (baseline only)."""
    n = len(curvature)
    bound = [min(v_cap, math.sqrt(mu * g / abs(k))) if abs(k) > 1e-9 else v_cap for k in curvature]
    back = bound[:]
    for i in range(n - 2, -1, -1):
        v = back[i + 1]
        ay = v * v * abs(curvature[i + 1])
        e = max(0.0, 1 - (ay / (mu * g)) ** 2) ** 0.5
        back[i] = min(back[i], math.sqrt(v * v + 2 * e * mu * g * seg[i]))
    v = back[0]
    t = 0.0
    for i in range(n - 1):
        ay = v * v * abs(curvature[i])
        e = max(0.0, 1 - (ay / (mu * g)) ** 2) ** 0.5
        vn = min(math.sqrt(v * v + 2 * min(e * mu * g, a_max) * seg[i]), back[i + 1])
        t += 2 * seg[i] / (v + vn)
        v = vn
    return t


def first_call_cost() -> None:
    code = (
        "import time; t0 = time.perf_counter(); import lapsim; t1 = time.perf_counter();"
        "tr = lapsim.load_track('Monza', step=1.0);"
        "car = lapsim.load_vehicle('subaru-wrx-sti-2010');"
        "t2 = time.perf_counter(); lap = lapsim.simulate_lap(tr, car); t3 = time.perf_counter();"
        "print(f'{t1-t0:.3f} {t2-t1:.3f} {t3-t2:.3f}')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    imp, load, first = (float(v) for v in out.stdout.split())
    print(
        f"first call in a fresh process: import lapsim {imp * 1e3:.0f} ms, load Monza@1m + car "
        f"{load * 1e3:.0f} ms, first simulate_lap {first * 1e3:.0f} ms "
        "(numba cache warm; the very first run after install also compiles)"
    )
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "lapsim", "--version"], capture_output=True, check=True)
    print(f"`lapsim --version` process: {(time.perf_counter() - t0) * 1e3:.0f} ms")


def main() -> None:
    import numpy as np

    import lapsim
    from lapsim.simulate import kernel
    from lapsim.simulate.lap import packed

    car = lapsim.load_vehicle("subaru-wrx-sti-2010")
    first_call_cost()
    for step in (1.0, 5.0):
        track = lapsim.load_track("Monza", step=step)
        path = track.centerline
        lapsim.simulate_lap(track, car)  # warm-up
        reps = 50 if step == 1.0 else 200
        best = (
            min(
                timeit.repeat(
                    lambda track=track: lapsim.simulate_lap(track, car), number=reps, repeat=5
                )
            )
            / reps
        )
        pv = packed(car)
        seg = np.ascontiguousarray(path.segment_length)
        args = (pv, np.ascontiguousarray(path.curvature), seg, True, np.zeros(0, dtype=np.int64))
        kbest = (
            min(timeit.repeat(lambda args=args: kernel.simulate(*args), number=reps, repeat=5))
            / reps
        )
        curv, segl = path.curvature.tolist(), seg.tolist()
        base = (
            min(
                timeit.repeat(lambda c=curv, s=segl: plain_python_profile(c, s), number=3, repeat=3)
            )
            / 3
        )
        n = len(path.x)
        lap = lapsim.simulate_lap(track, car)
        print(
            f"Monza @ {step:g} m ({n} points, lap {lap.lap_time:.3f} s, {lap.passes} forward "
            f"pass(es)): simulate_lap {best * 1e3:.3f} ms ({best / n * 1e9:.0f} ns/point), "
            f"kernel alone {kbest * 1e3:.3f} ms; plain-Python point-mass baseline "
            f"{base * 1e3:.1f} ms ({base / n * 1e6:.2f} us/point) -> {base / best:.0f}x faster "
            "with the full powertrain model"
        )


if __name__ == "__main__":
    main()
