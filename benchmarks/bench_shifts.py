"""Benchmark: the shift-point study on Monza with the STI (issue 9 target: under 10 s).

Run with ``python benchmarks/bench_shifts.py``. Prints, for each search (the report's local
search from the driver model's gears, and the same from the dynamic programme's schedule),
the lap time found, the laps simulated and the wall time, beside the time of one lap
simulation in the same run (the ratio is what compares across machines). Asserts nothing.
"""

from __future__ import annotations

import time

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.shifts import global_schedule, optimize_shifts


def main() -> None:
    car = load_vehicle("subaru-wrx-sti-2010")
    for name in ("Monza", "Norisring", "fsg"):
        track = load_track(name)
        vehicle = car if name != "fsg" else load_vehicle("fsae")
        optimize_shifts(track, vehicle, max_sweeps=1)  # compiled and warm
        started = time.perf_counter()
        lap = simulate_lap(track, vehicle)
        one = time.perf_counter() - started
        started = time.perf_counter()
        global_schedule(track, vehicle)
        dp = time.perf_counter() - started
        print(
            f"{name} / {vehicle.name}: driver model {lap.lap_time:.3f} s, "
            f"one lap {one * 1e3:.1f} ms"
        )
        print(f"  dynamic programme alone: {dp:.2f} s ({dp / one:.0f} laps' time)")
        for method in ("local", "both"):
            started = time.perf_counter()
            r = optimize_shifts(track, vehicle, method=method)
            wall = time.perf_counter() - started
            print(
                f"  {method:5s}: {r.lap.lap_time:.3f} s ({r.time_gained:+.3f} s, {r.method} "
                f"search won, {len(r.shifts)} shifts, {len(r.evaluations)} laps) in {wall:.2f} s"
            )


if __name__ == "__main__":
    main()
