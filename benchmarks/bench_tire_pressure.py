"""Benchmark: the tyre-pressure search's time, and the best pressure per track for the STI.

Run with ``python benchmarks/bench_tire_pressure.py``. Prints figures; asserts nothing. The
time of ``optimize_pressure`` (a 19-point sweep, then a bounded search from 17, 26 and 35 psi)
on Monza with the STI and the track's reference line, best of ``--repeat``, beside the time
of one lap in the same run (the ratio is what to compare across machines); then the pressure
found on a fast, a medium and a slow track with the STI's illustrative grip surface.
Target (issue 10): the search with a fixed line in under 2 s.
"""

from __future__ import annotations

import argparse
import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.tire_pressure import optimize_pressure, psi

CAR = "subaru-wrx-sti-2010"


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    car = load_vehicle(CAR)
    monza = load_track("Monza")
    result = optimize_pressure(monza, car)  # compiled and warm
    lap = best(lambda: simulate_lap(monza, car), args.repeat)
    search = best(lambda: optimize_pressure(monza, car), args.repeat)
    laps = len(result.evaluations) + 1
    print(f"Monza / {car.name}, fixed line (best of {args.repeat})")
    print(
        f"  one lap {lap * 1e3:.1f} ms; search {search:.2f} s = {search / lap:.0f} laps' time "
        f"({laps} laps run)"
    )
    print()
    print(
        f"{'track':12s} {'mean speed':>10s} {'found':>10s} {'lap s':>9s} {'at 32 psi':>9s}  status"
    )
    for name in ("Monza", "Norisring", "small_track"):
        r = optimize_pressure(load_track(name), car)
        found = "-" if r.pressure is None else psi(r.pressure)
        print(
            f"{name:12s} {r.lap.speed.mean():8.1f} m/s {found:>10s} {r.lap.lap_time:9.3f} "
            f"{r.baseline.lap_time:9.3f}  {r.status}"
        )


if __name__ == "__main__":
    main()
