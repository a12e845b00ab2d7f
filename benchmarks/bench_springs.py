"""Benchmark: the spring study's time, and the springs it finds for the STI per weight
distribution; the per-axle tyre-pressure search's time.

Run with ``python benchmarks/bench_springs.py``. Prints figures; asserts nothing. The time of
``study_springs`` on Monza with the STI (an 11 x 11 grid and five guesses per weight
distribution, ``--workers`` threads) and of ``optimize_axle_pressures`` (a 7 x 7 grid, then
the searches), on the car's minimum-curvature line (the studies' default, optimized once
beforehand), each lap the fastest on its own gear schedule and the car as it is's, each
beside the time of one lap in the same run: their ratio, in laps, is what to compare across
machines.
"""

from __future__ import annotations

import argparse
import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.axle_pressures import optimize_axle_pressures, pair_text
from lapsim.studies.line import study_line
from lapsim.studies.springs import rate, study_springs

CAR = "subaru-wrx-sti-2010"


def timed(fn):
    started = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--track", default="Monza")
    args = parser.parse_args()
    car = load_vehicle(CAR)
    track = load_track(args.track)
    line, took = timed(lambda: study_line(track, car))
    simulate_lap(line.path, car)  # compiled and warm
    lap = min(timed(lambda: simulate_lap(line.path, car))[1] for _ in range(5))
    print(
        f"{args.track} / {car.name} on the mincurv line ({took:.2f} s to optimize, once): "
        f"one lap {lap * 1e3:.1f} ms"
    )
    for objective in ("stiffness", "lap-time"):
        result, took = timed(
            lambda objective=objective: study_springs(
                track,
                car,
                weights=[0.65, 0.60, 0.55],
                objective=objective,
                workers=args.workers,
                line=line,
            )
        )
        laps = len(result.evaluations)
        print(
            f"setup springs --objective {objective}: {took:.2f} s for {laps} laps on "
            f"{args.workers} threads ({took / lap:.0f} one-lap times, {laps / took:.0f} laps/s)"
        )
        for w in result.weights:
            f = w.found
            found = "-" if f is None else f"{rate(f.rate_front)} / {rate(f.rate_rear)}"
            found += "" if f is None else f", {f.lap_time:.3f} s"
            print(f"  {w.weight_front:.0%} front: {w.status}: {found}; own {w.own.lap_time:.3f} s")
    per_axle = load_vehicle(CAR, ["tire.pressure_rear=32psi"])
    result, took = timed(
        lambda: optimize_axle_pressures(track, per_axle, workers=args.workers, line=line)
    )
    print(
        f"setup tire-pressure, per axle: {took:.2f} s for {len(result.evaluations)} laps "
        f"({took / lap:.0f} one-lap times): {result.status}, "
        f"{'-' if result.pressures is None else pair_text(result.pressures)}, "
        f"{result.lap.lap_time:.3f} s (own {result.baseline.lap_time:.3f} s)"
    )


if __name__ == "__main__":
    main()
