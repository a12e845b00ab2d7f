"""Benchmark: ``mintime`` (optimal control with CasADi and IPOPT), point mass and load transfer.

Run with ``.venv/bin/python benchmarks/bench_mintime.py``. Prints figures; asserts nothing.
Every time is also given as a ratio to a baseline measured in the same run on the same track
(one ``simulate_lap`` of the track's reference line, best of several), since the machines are
noisy. "In all" is the wall time of ``optimize_line(..., "mintime")``: the mincurv warm start,
building the NLP, IPOPT and the lap simulation of the result, casadi already imported (its
import time is printed separately); the process's CPU time is given too (on a loaded machine
it is the closer measure of the work done).

Cases:

- the point mass on a ~5 km circuit at 2 m (Nuerburgring, 5.1 km), the TUM research car (no
  shift time or throttle lag, so the optimal control and the re-simulated lap times are
  comparable) and the formula car (8 gears, 0.03 s shifts);
- the TUM research car on berlin_2018 and modena_2019 with both models, with TUM's clearance
  (width_opt = 3.4 m: the 2.0 m car plus 0.7 m each side) and with lapsim's default (0.25 m).
  TUM reports 85.8 s on berlin_2018 for its double-track model of this car;
- an open course, the skidpad (a figure eight), with the fsae car without shift time;
- the cars with a gearbox, the STI (six gears, 0.35 s shifts, throttle and turbo lag) and the
  FSAE car (six gears, 0.25 s shifts, throttle lag), on Monza, Norisring, the oval and fsg
  (``--gearbox`` runs only these): the rounds of optimal control, lap simulation and gear
  schedule, their IPOPT iterations and lap times, and the agreement.
"""

from __future__ import annotations

import subprocess
import sys
import time

TUM_BERLIN = 85.8  # [s] TUM's double-track result for its research car on berlin_2018
TUM_MARGIN = 0.7  # [m] TUM's width_opt 3.4 m minus the 2.0 m car, per side


def casadi_import_time() -> float:
    code = "import time; t = time.perf_counter(); import casadi; print(time.perf_counter() - t)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout)


def baseline(track, car) -> float:
    """Best of 20 lap simulations of the reference line. [s]"""
    from lapsim.simulate.lap import simulate_lap

    simulate_lap(track, car)
    best = float("inf")
    for _ in range(20):
        t0 = time.perf_counter()
        simulate_lap(track, car)
        best = min(best, time.perf_counter() - t0)
    return best


def run(track, car, base, label, **options):
    from lapsim.optimize.api import optimize_line

    t0, c0 = time.perf_counter(), time.process_time()
    result = optimize_line(track, car, "mintime", **options)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    e = result.extra
    ocp, sim = e["lap_time_ocp_s"], result.lap_time
    parts = ", ".join(
        f"{key[5:-2]} {e[key]:.2f} s"
        for key in ("time_warm_start_s", "time_build_s", "time_ipopt_s")
        if key in e
    )
    stages = (
        f" ({e['ipopt_iterations_point_mass']} point mass + "
        f"{e['ipopt_iterations'] - e['ipopt_iterations_point_mass']} load transfer)"
        if "ipopt_iterations_point_mass" in e
        else ""
    )
    print(
        f"{label:<46} {wall:6.2f} s in all = {wall / base:6.0f} x baseline  (CPU {cpu:.2f} s)  "
        f"[{parts}]"
    )
    print(
        f"{'':<46} {result.status}, {e['ipopt_iterations']} IPOPT iterations{stages}, "
        f"{e['step_m']:.2f} m grid"
    )
    print(
        f"{'':<46} lap time {sim:.3f} s (lap simulation), optimal control {ocp:.3f} s "
        f"({100 * (ocp / sim - 1):+.2f} %), {e['warm_start']} start "
        f"{e['lap_time_start_s']:.3f} s"
    )
    rounds = ", ".join(
        f"{its} it. {o:.3f}/{'-' if t is None else f'{t:.3f}'} s"
        for its, o, t in zip(
            e["round_iterations"], e["round_lap_times_ocp_s"], e["round_lap_times_s"], strict=True
        )
    )
    print(
        f"{'':<46} {e['rounds']} rounds, schedule {e['schedule']}, {e['shifts']} shifts, "
        f"round {e['best_round']} returned: [{rounds}] (optimal control/lap simulation)"
    )
    return result


def resimulated_fine(track, car, result, step=0.5) -> float:
    """The lap simulation of the same line at a finer step. [s]"""
    from lapsim.simulate.lap import simulate_lap

    return simulate_lap(track.line(result.lam, step=step), car).lap_time


def gearbox_cases(load_track, load_vehicle) -> None:
    """The STI and the FSAE car on Monza, Norisring, the oval and fsg."""
    print("\n== cars with a gearbox: the optimal control drives the lap simulation's schedule ==")
    for name in ("subaru-wrx-sti-2010", "fsae"):
        car = load_vehicle(name)
        for track_name in ("oval", "fsg", "Norisring", "Monza"):
            track = load_track(track_name)
            base = baseline(track, car)
            print(f"baseline: simulate_lap of {track_name}'s reference line: {base * 1e3:.2f} ms")
            run(track, car, base, f"{track_name}, {name}")


def main() -> None:
    imp = casadi_import_time()
    import casadi

    del casadi  # imported here only so that no run below pays for the import

    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle

    print(f"import casadi in a fresh process: {imp * 1e3:.0f} ms")
    if "--gearbox" in sys.argv[1:]:
        gearbox_cases(load_track, load_vehicle)
        return
    research, formula = load_vehicle("tum-research-car"), load_vehicle("formula")

    print("\n== point mass, ~5 km circuit at 2 m ==")
    nurburg = load_track("Nuerburgring")
    base = baseline(nurburg, research)
    print(
        f"baseline: simulate_lap of the reference line, Nuerburgring ({nurburg.length:.0f} m, "
        f"{len(nurburg)} stations): {base * 1e3:.2f} ms"
    )
    result = run(nurburg, research, base, "Nuerburgring, tum-research-car")
    print(f"{'':<46} re-simulated at 0.5 m: {resimulated_fine(nurburg, research, result):.3f} s")
    run(nurburg, formula, base, "Nuerburgring, formula (8 gears, 0.03 s shifts)")

    for name in ("berlin_2018", "modena_2019"):
        track = load_track(name)
        base = baseline(track, research)
        print(f"\n== tum-research-car on {name} ({track.length:.0f} m) ==")
        print(f"baseline: simulate_lap of the reference line: {base * 1e3:.2f} ms")
        for margin, why in ((TUM_MARGIN, "TUM clearance 0.7 m"), (None, "default 0.25 m")):
            pm = run(track, research, base, f"point mass, {why}", margin=margin)
            if margin == TUM_MARGIN:
                print(
                    f"{'':<46} re-simulated at 0.5 m: {resimulated_fine(track, research, pm):.3f} s"
                )
            lt = run(
                track, research, base, f"load transfer, {why}", margin=margin, model="load_transfer"
            )
            if name == "berlin_2018" and margin == TUM_MARGIN:
                ocp = lt.extra["lap_time_ocp_s"]
                print(
                    f"{'':<46} TUM's double track: {TUM_BERLIN} s; this one "
                    f"{100 * (ocp / TUM_BERLIN - 1):+.2f} %"
                )
        cold = run(
            track,
            research,
            base,
            "load transfer from centerline, TUM clearance",
            margin=TUM_MARGIN,
            model="load_transfer",
            warm_start="centerline",
        )
        del cold

    # an open course that crosses itself, from 1 m/s in the optimal control and from rest in
    # the lap simulation (no shifts or throttle lag, so the two differ by that launch)
    skidpad = load_track("skidpad")
    fsae = load_vehicle(
        "fsae", ["transmission.shift_time=0 s", "engine.throttle_time_constant=0 s"]
    )
    base = baseline(skidpad, fsae)
    print(
        f"\n== open course: skidpad ({skidpad.length:.0f} m, figure eight), fsae without shift "
        f"time ==\nbaseline: simulate_lap of the reference line: {base * 1e3:.2f} ms"
    )
    run(skidpad, fsae, base, "point mass, skidpad")
    gearbox_cases(load_track, load_vehicle)


if __name__ == "__main__":
    main()
