"""Benchmark: the tyre-pressure search's time, and the best pressure per track for the STI.

Run with ``python benchmarks/bench_tire_pressure.py``. Prints figures; asserts nothing. The
time of ``optimize_pressure`` (a 19-point sweep, then a bounded search from 17, 26 and 35 psi)
on Monza with the STI on its minimum-curvature line (the study's default, optimized once
beforehand), each pressure's lap the fastest on its own gear schedule and the car as it is's,
best of ``--repeat``, beside the time of one lap in the same run (the ratio is what to
compare across machines); then the pressure found on a fast, a medium and a slow track with
the STI's illustrative grip surface, on the mincurv line and on the centre line.
Target (issue 10): the search with a fixed line in under 2 s.
"""

from __future__ import annotations

import argparse
import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.line import study_line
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
    line = study_line(monza, car)
    result = optimize_pressure(monza, car, line=line)  # compiled and warm
    lap = best(lambda: simulate_lap(line.path, car), args.repeat)
    search = best(lambda: optimize_pressure(monza, car, line=line), args.repeat)
    laps = len(result.evaluations) + 1
    print(f"Monza / {car.name}, on the mincurv line, fixed (best of {args.repeat})")
    print(
        f"  one lap {lap * 1e3:.1f} ms; search {search:.2f} s = {search / lap:.0f} laps' time "
        f"({laps} laps run)"
    )
    print()
    print(
        f"{'track':12s} {'line':10s} {'mean speed':>10s} {'found':>10s} {'lap s':>9s} "
        f"{'at 32 psi':>9s}  status"
    )
    for name in ("Monza", "Norisring", "small_track"):
        for which in ("mincurv", "centerline"):
            r = optimize_pressure(load_track(name), car, line=which)
            found = "-" if r.pressure is None else psi(r.pressure)
            print(
                f"{name:12s} {which:10s} {r.lap.speed.mean():8.1f} m/s {found:>10s} "
                f"{r.lap.lap_time:9.3f} {r.baseline.lap_time:9.3f}  {r.status}"
            )


if __name__ == "__main__":
    main()
