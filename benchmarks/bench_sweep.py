"""Benchmark: a 100-point design sweep on a 5 km circuit, on one thread and on two.

Run with ``python benchmarks/bench_sweep.py``. Prints figures; asserts nothing. A 10 x 10 grid
(tyre pressure 17-35 psi x mass 1450-1720 kg) on Monza (5.8 km) with the STI and the track's
reference line, with 1 and 2 worker threads, beside the time of one lap in the same run (the
ratios are what to compare across machines). Target (issue 10): under 5 s on 2 local cores.
"""

from __future__ import annotations

import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.sweep import parse_axis, plan, run_sweep

CAR = "subaru-wrx-sti-2010"
AXES = ("tire.pressure=17psi:35psi:2psi", "mass=1450kg:1720kg:30kg")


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
    for workers in (1, 2):
        started = time.perf_counter()
        result = run_sweep(monza, car, axes, points, workers=workers)
        took = time.perf_counter() - started
        best = result.best()
        print(
            f"  {workers} worker(s): {took:.2f} s = {took / lap:.0f} laps' time "
            f"({took / len(points) * 1e3:.1f} ms a point); best {best['lap_time_s']:.3f} s, "
            f"{len(result.failed)} failed"
        )


if __name__ == "__main__":
    main()
