"""Benchmark: a sensitivity table's time, what it still flags, and the report-style rows.

Run with ``python benchmarks/bench_sensitivity.py``. Prints figures; asserts nothing.

1. The time of the default 10-parameter table on Monza with the STI on its minimum-curvature
   line (optimized once beforehand; the study's default) with the gear schedules shared, best
   of ``--repeat``, beside the time of one lap in the same run (the ratio is what to compare
   across machines), and the laps it ran. Target (issue 9): under 5 s with a fixed line.
2. The rows it flags not smooth, with their one-sided differences and whose schedules the
   minus and plus laps are on, on Monza and Norisring, on the mincurv line and the centre
   line (docs/methods/sensitivity.md).
3. The rev limit +100 rpm and throttle response (time constants -1 %) rows on a fast circuit
   (Monza), a tight one (Norisring) and the oval, on the mincurv line.
"""

from __future__ import annotations

import argparse
import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.line import study_line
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
    line = study_line(monza, car)
    result = sensitivity(monza, car, line=line)  # compiled and warm
    lap = best(lambda: simulate_lap(line.path, car), args.repeat)
    table = best(lambda: sensitivity(monza, car, line=line), args.repeat)
    print(
        f"Monza / {car.name}, default 10-parameter table on the mincurv line, schedules "
        f"shared (best of {args.repeat})"
    )
    print(
        f"  one lap {lap * 1e3:.1f} ms; table {table:.2f} s = {table / lap:.0f} laps' time; "
        f"{result.laps} laps run ({result.rounds} rounds of sharing, {result.refused} refused)"
    )
    print()
    print("not smooth (one-sided differences minus/plus; schedules of the minus and plus laps):")
    for name in ("Monza", "Norisring"):
        track = load_track(name)
        for which in ("mincurv", "centerline"):
            r = sensitivity(track, car, line=which)
            rough = [row for row in r.rows if not row.smooth]
            print(f"  {name} {which}: base {r.lap_time:.3f} s, {len(rough)} flagged")
            for row in rough:
                back, ahead = r.lap_time - row.lap_time_minus, row.lap_time_plus - r.lap_time
                print(
                    f"    {row.param:28s} {row.step:>8s} {back:+.4f} / {ahead:+.4f} s; "
                    f"{row.schedules[0]} / {row.schedules[1]}"
                )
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
