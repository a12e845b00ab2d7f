"""Survey: does a strictly more capable car ever lap slower? (issue 9's property)

Run with ``python benchmarks/bench_monotone.py [--schedule own|shared] [--gears
driver|optimal] [--line centerline|mincurv] [--study sensitivity|sweep|both] [--step-m M]
[--cars CAR,...] [TRACK ...]``. For every bundled circuit and course (or those named) and
every bundled car (or those named), the car as it is against six improvements of it: rev
limit +100 rpm, power +1 %, mass -1 %, shift time -10 %, friction +1 %, drag area -1 %.
Prints each case that is slower by more than 1 ms, and the count. ``--step-m``: resample
every track, for a quick survey of the optimal schedule, whose programme is slow on a fine
step.

- ``--gears driver`` (default): each car's own schedule is the driver model's gears (the lap
  simulation's own); ``optimal``: its least-time schedule (``simulate_lap(...,
  gears="optimal")``, the exact dynamic programme of :mod:`lapsim.simulate.gears`; the
  studies' ``--gears optimal``).
- ``--schedule own`` (default): one lap per car, on its own schedule, compared
  (``--schedule driver`` and ``--schedule optimal`` are ``own`` with those ``--gears``).
- ``--schedule shared``: the comparisons as the studies make them, gear schedules shared
  (:mod:`lapsim.studies.schedules`), each car's own schedule as ``--gears`` says (with
  ``optimal``: what ``lapsim sensitivity|sweep --gears optimal`` compares).
- ``--study sensitivity``: one table of the six steps (``lapsim sensitivity``): the plus car
  must not be slower than the car as it is, nor the car as it is than the minus car.
  ``--study sweep``: per improvement a 5-point sweep along its axis, two steps either way
  (``lapsim sweep``): of two neighbours the more capable must not be the slower. ``both``
  (default) runs the two.

``--line``: the line every lap drives, the track's centre line (default) or the car's
minimum-curvature line (optimized once per track and car, as the studies do). Asserts
nothing: this is the measurement behind the property, not the test of it. (On a fixed
schedule the property holds: ``tests/regression/test_monotone_fixed_schedule.py``; with
sharing: ``tests/unit/studies/test_sharing.py``.)
"""

from __future__ import annotations

import argparse
import itertools
import time
import warnings

from lapsim.io.track_catalog import load_track, track_names
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.line import study_line
from lapsim.studies.parameters import IMPROVEMENTS, parameter, with_value
from lapsim.studies.sensitivity import parse_steps, sensitivity
from lapsim.studies.sweep import Axis, run_sweep

CARS = ("subaru-wrx-sti-2010", "fsae", "formula", "tum-research-car")
NOISE = 1e-3  # [s]
#: Points of each sweep along an improvement's axis (two steps either way).
SWEEP_STEPS = 2


class Tally:
    """The comparisons made and those where the more capable car was slower."""

    def __init__(self) -> None:
        self.total = self.slower = self.skipped = 0
        self.worst = 0.0

    def compare(self, where: str, better: float, worse: float) -> None:
        """``better`` is the lap time of the more capable car, ``worse`` the other's. [s]"""
        if better != better or worse != worse:  # a car that could not be made (NaN)
            self.skipped += 1
            return
        self.total += 1
        if better > worse + NOISE:
            self.slower += 1
            self.worst = max(self.worst, better - worse)
            print(f"slower: {where} {worse:9.3f} -> {better:9.3f} s (+{better - worse:.3f})")


def fixed(track, path, car, name, schedule: str, tally: Tally) -> None:
    """One lap per car, on its own driver-model or least-time schedule."""

    def lap_time(vehicle) -> float:
        return simulate_lap(path, vehicle, gears=schedule).lap_time

    base = lap_time(car)
    for p_name, step_text in IMPROVEMENTS:
        p = parameter(p_name)
        try:
            better = with_value(car, p, p.parse_step(step_text).new_value(p.value(car)))
        except Exception:  # a rev limit past the end of a torque table
            tally.skipped += 1
            continue
        where = f"{track.name:24s} {name:20s} {p_name} {step_text:8s}"
        tally.compare(where, lap_time(better), base)


def improvements(car, tally: Tally) -> list[tuple[str, str]]:
    """The improvements that change ``car`` (a relative step of a zero value, such as the
    shift time of a car with one gear, changes nothing: counted as not possible)."""
    out = []
    for p_name, step_text in IMPROVEMENTS:
        p = parameter(p_name)
        if p.parse_step(step_text).relative and p.value(car) == 0.0:
            tally.skipped += 1
            continue
        out.append((p_name, step_text))
    return out


def shared_sensitivity(track, line, car, name, tally: Tally, gears: str = "driver") -> int:
    """The six improvements as one sensitivity table; returns the laps it ran."""
    steps = parse_steps([f"{p}={s}" for p, s in improvements(car, tally)])
    result = sensitivity(track, car, steps, line=line, skip_invalid=True, gears=gears)
    for row in result.rows:
        where = f"{track.name:24s} {name:20s} {row.param} {row.step:8s}"
        tally.compare(f"{where} plus ", row.lap_time_plus, result.lap_time)
        tally.compare(f"{where} minus", result.lap_time, row.lap_time_minus)
    return result.laps


def shared_sweep(track, line, car, name, tally: Tally, gears: str = "driver") -> int:
    """Per improvement a sweep along its axis; returns the laps it ran."""
    laps = 0
    for p_name, step_text in improvements(car, Tally()):
        p = parameter(p_name)
        step = p.parse_step(step_text)
        x = p.value(car)
        ends = sorted(step.new_value(x, s) for s in (-SWEEP_STEPS, SWEEP_STEPS))
        width = (ends[1] - ends[0]) / (2 * SWEEP_STEPS)
        axis = Axis(p, ends[0], ends[1], width, f"{p_name} {step_text} x{SWEEP_STEPS} each way")
        points = [[v] for v in axis.values]
        result = run_sweep(track, car, [axis], points, line=line, workers=1, gears=gears)
        rows = result.rows
        laps += round(result.sharing.get("laps_per_point", 1.0) * len(result.done))
        up = step.amount > 0  # whether a larger value is the more capable car
        for a, b in itertools.pairwise(rows):
            lo, hi = (a, b) if up else (b, a)  # lo: less capable, hi: more capable
            t_lo = lo["lap_time_s"] if lo and lo["status"] == "ok" else float("nan")
            t_hi = hi["lap_time_s"] if hi and hi["status"] == "ok" else float("nan")
            where = f"{track.name:24s} {name:20s} {p_name} point {lo['point']}->{hi['point']}"
            tally.compare(where, t_hi, t_lo)
    return laps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--schedule", choices=("own", "shared", "driver", "optimal"), default="own")
    parser.add_argument("--gears", choices=("driver", "optimal"), default="driver")
    parser.add_argument("--line", choices=("centerline", "mincurv"), default="centerline")
    parser.add_argument("--study", choices=("sensitivity", "sweep", "both"), default="both")
    parser.add_argument("--step-m", type=float, default=None)
    parser.add_argument("--cars", default=",".join(CARS))
    parser.add_argument("tracks", nargs="*")
    args = parser.parse_args()
    if args.schedule in ("driver", "optimal"):  # the older spelling: own, with those gears
        args.schedule, args.gears = "own", args.schedule
    names = args.tracks or track_names()
    started = time.perf_counter()
    tally = Tally()
    laps = 0
    for name in names:
        track = load_track(name, step=args.step_m)
        for car_name in args.cars.split(","):
            car = load_vehicle(car_name)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                line = study_line(track, car, args.line)
                if args.schedule != "shared":
                    fixed(track, line.path, car, car_name, args.gears, tally)
                    continue
                if args.study in ("sensitivity", "both"):
                    laps += shared_sensitivity(track, line, car, car_name, tally, args.gears)
                if args.study in ("sweep", "both"):
                    laps += shared_sweep(track, line, car, car_name, tally, args.gears)
            print(
                f"  done {name} / {car_name}: {tally.slower} of {tally.total} slower so far, "
                f"{time.perf_counter() - started:.0f} s",
                flush=True,
            )
    what = f"{args.schedule} schedules, {args.gears} gears on the {args.line} line"
    if args.schedule == "shared":
        what += f" ({args.study}; {laps} laps)"
    print(
        f"{what}: {tally.slower} of {tally.total} comparisons slower by more than "
        f"{NOISE * 1e3:.0f} ms (worst +{tally.worst:.3f} s); {tally.skipped} not possible (a "
        f"rev limit past a torque table, a step of a zero value); "
        f"{time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
