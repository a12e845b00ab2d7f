"""Benchmark: a sensitivity table's time, and the report-style table for the STI.

Run with ``python benchmarks/bench_sensitivity.py``. Prints figures; asserts nothing. The
time of the default 10-parameter table (21 laps on the track's reference line) on Monza with
the STI, best of ``--repeat``, beside the time of one lap simulation in the same run (the
ratio is what to compare across machines); then the rev limit +100 rpm and throttle response
(time constant -1 %) rows on a fast circuit (Monza), a tight one (Norisring) and the oval.
Target (issue 9): the 10-parameter table with a fixed line in under 5 s.
"""

from __future__ import annotations

import argparse
import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.sensitivity import parse_steps, sensitivity

CAR = "subaru-wrx-sti-2010"
REPORT_STEPS = ["engine.rev_limit=+100rpm", "engine.response=-1%"]


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    car = load_vehicle(CAR)
    monza = load_track("Monza")
    sensitivity(monza, car)  # compiled and warm
    lap = best(lambda: simulate_lap(monza, car), args.repeat)
    table = best(lambda: sensitivity(monza, car), args.repeat)
    print(f"Monza / {car.name}, default 10-parameter table, fixed line (best of {args.repeat})")
    print(f"  one lap {lap * 1e3:.1f} ms; table {table:.2f} s = {table / lap:.0f} laps' time")
    print()
    print(f"{'track':12s} {'lap s':>9s} {'param':32s} {'step':>8s} {'s/step':>9s}  smooth")
    for name in ("Monza", "Norisring", "oval"):
        result = sensitivity(load_track(name), car, parse_steps(REPORT_STEPS))
        for r in result.rows:
            print(
                f"{name:12s} {result.lap_time:9.3f} {r.param:32s} {r.step:>8s} "
                f"{r.sensitivity:+9.4f}  {'yes' if r.smooth else 'no: ' + r.note}"
            )


if __name__ == "__main__":
    main()
