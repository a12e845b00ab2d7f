"""Benchmark: the least-time gear schedule and the shift-point study.

Run with ``python benchmarks/bench_shifts.py [--study] [TRACK:CAR[:LINE] ...]`` (default
Monza with the STI at the default 2 m step, Norisring with the STI, fsg with the FSAE car on
the reference line and on its minimum-curvature line). ``LINE`` is a line method of
:func:`lapsim.optimize.api.optimize_line` (``mincurv``, ``shortest``, ...), run for the car
first; without it the track's reference line. Prints, for each, the lap on the driver model's
gears and on the programme's least-time schedule, the programme's wall time (best of three)
beside one lap simulation's (best of five, same run) and their ratio, which is what compares
across machines (issue 18's targets: Monza/STI under 0.5 s, fsg under 0.1 s), and the states
the programme kept. ``--study`` also runs ``setup shifts`` (local, and both searches; the
reference line only). Asserts nothing.
"""

from __future__ import annotations

import argparse
import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line
from lapsim.simulate.gears import least_time_schedule
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.shifts import optimize_shifts

CASES = (
    "Monza:subaru-wrx-sti-2010",
    "Norisring:subaru-wrx-sti-2010",
    "fsg:fsae",
    "fsg:fsae:mincurv",
)


def best_of(repeats: int, run) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", action="store_true", help="also run setup shifts")
    parser.add_argument("cases", nargs="*", metavar="TRACK:CAR")
    args = parser.parse_args()
    for case in args.cases or CASES:
        name, car_name, *method = case.split(":")
        track, car = load_track(name), load_vehicle(car_name)
        line = optimize_line(track, car, method[0]).path if method else track.centerline
        plan = least_time_schedule(line, car)  # compiled and warm
        driver = simulate_lap(line, car)
        one = best_of(5, lambda: simulate_lap(line, car))  # noqa: B023
        dp = best_of(3, lambda: least_time_schedule(line, car))  # noqa: B023
        lap = simulate_lap(line, car, gears=plan.gears)
        where = f"{name} ({method[0]} line)" if method else name
        print(
            f"{where} / {car.name}: {len(line.x)} points; driver model {driver.lap_time:.3f} s "
            f"({_shifts(driver.gear)} shifts), optimal {lap.lap_time:.3f} s "
            f"({lap.lap_time - driver.lap_time:+.3f} s, {_shifts(plan.gears)} shifts; "
            f"programme {plan.time:.6f} s, bound {plan.bound:.6f} s, "
            f"{'certified' if plan.certified else 'not certified'}, {plan.rounds} rounds)"
        )
        print(
            f"  one lap {one * 1e3:.2f} ms; programme {dp:.3f} s = {dp / one:.0f} laps' time; "
            f"states per point {plan.widths.mean():.0f} mean, {plan.widths.max()} most, "
            f"{plan.kept} kept; the lap on the schedule - the programme's: "
            f"{lap.lap_time - plan.time:+.1e} s"
        )
        if args.study and not method:
            for method in ("local", "both"):
                started = time.perf_counter()
                r = optimize_shifts(track, car, method=method)
                wall = time.perf_counter() - started
                print(
                    f"  setup shifts {method:5s}: {r.lap.lap_time:.3f} s ({r.time_gained:+.3f} s, "
                    f"{r.method} won, from {r.seed_lap_time:.3f} s, {len(r.shifts)} shifts, "
                    f"{len(r.evaluations)} laps) in {wall:.2f} s"
                )


def _shifts(gears) -> int:
    return int((gears[1:] != gears[:-1]).sum())


if __name__ == "__main__":
    main()
