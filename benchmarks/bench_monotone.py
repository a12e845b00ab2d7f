"""Survey: does a strictly more capable car ever lap slower? (issue 9's property)

Run with ``python benchmarks/bench_monotone.py [--schedule driver|optimal] [--step-m M]
[--cars CAR,...] [TRACK ...]`` (``--step-m``: resample every track, for a quick survey of the
optimal schedule, whose programme takes minutes on a fine step).
For every bundled circuit and course (or those named) and every bundled car, the lap time of
the car as it is against six improvements of it: rev limit +100 rpm, power +1 %, mass -1 %,
shift time -10 %, friction +1 %, drag area -1 %. Prints each case that is slower by more than
1 ms, and the count. ``--schedule driver`` drives the laps in the driver model's gears (the
lap simulation's), ``optimal`` on each car's own least-time schedule (``simulate_lap(...,
gears="optimal")``, the exact dynamic programme of :mod:`lapsim.simulate.gears`). Asserts
nothing: this is the measurement behind the property, not the test of it. (On a fixed schedule
the property holds: ``tests/regression/test_monotone_fixed_schedule.py``.)
"""

from __future__ import annotations

import argparse
import time
import warnings

from lapsim.io.track_catalog import load_track, track_names
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.parameters import IMPROVEMENTS, parameter, with_value

CARS = ("subaru-wrx-sti-2010", "fsae", "formula", "tum-research-car")
NOISE = 1e-3  # [s]


def lap_time(track, car, schedule: str) -> float:
    return simulate_lap(track, car, gears=schedule).lap_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--schedule", choices=("driver", "optimal"), default="driver")
    parser.add_argument("--step-m", type=float, default=None)
    parser.add_argument("--cars", default=",".join(CARS))
    parser.add_argument("tracks", nargs="*")
    args = parser.parse_args()
    names = args.tracks or track_names()
    started = time.perf_counter()
    slower = total = skipped = 0
    worst = 0.0
    for name in names:
        track = load_track(name, step=args.step_m)
        for car_name in args.cars.split(","):
            car = load_vehicle(car_name)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                base = lap_time(track, car, args.schedule)
                for path, step_text in IMPROVEMENTS:
                    p = parameter(path)
                    step = p.parse_step(step_text)
                    try:
                        better = with_value(car, p, step.new_value(p.value(car)))
                    except Exception:  # a rev limit past the end of a torque table
                        skipped += 1
                        continue
                    t = lap_time(track, better, args.schedule)
                    total += 1
                    if t > base + NOISE:
                        slower += 1
                        worst = max(worst, t - base)
                        print(
                            f"slower: {name:24s} {car_name:20s} {path} {step_text:8s} "
                            f"{base:9.3f} -> {t:9.3f} s (+{t - base:.3f})"
                        )
    print(
        f"{args.schedule} gears: {slower} of {total} improvements slower by more than "
        f"{NOISE * 1e3:.0f} ms (worst +{worst:.3f} s); {skipped} not possible (a rev limit "
        f"past a torque table); {time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
