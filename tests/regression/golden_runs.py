"""Golden runs: real circuits and cars whose results are stored in ``golden/``.

Regenerate on purpose only (after a deliberate model change), and say why in the commit:

    .venv/bin/python -m tests.regression.golden_runs

This writes every golden of the lap simulation: the three runs of :data:`RUNS` (read by
``test_golden.py``) and ``all_tracks.json``, the lap and sector times of every bundled track
with every bundled car (read by ``test_all_tracks.py``); about 15 s on 2 cores. Each file's
``generated`` entry says how it was made (command, commit, date, machine). The lap simulation
is deterministic: the three runs' files, made at commit c2b7ff2 (2026-12-14, machine not
recorded), were reproduced to 1.1e-11 s and 1e-11 m/s at commit b2d8ac6 on an Intel Xeon
(Emerald Rapids) with OpenBLAS's SkylakeX, Haswell and Prescott kernels, with
NUMBA_CPU_NAME=generic and with NumPy's loops at SSE4.2; the tolerances of ``test_golden.py``
are for deliberate model changes that should not move a figure, not for machines (for
``all_tracks.json``, see ``test_all_tracks.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).parent / "golden"
#: (track, car, step) of each golden run.
RUNS = [
    ("Monza", "subaru-wrx-sti-2010", 2.0),
    ("Silverstone", "formula", 2.0),
    ("fsg", "fsae", 0.5),
]
#: Spacing of the stored speed trace. [m]
TRACE_STEP = 25.0


#: Lap and sector times of every bundled track with every bundled car, at the default step.
ALL_TRACKS = GOLDEN / "all_tracks.json"


def golden_name(track: str, car: str) -> str:
    return f"{track}__{car}.json"


def all_tracks_cases() -> list[tuple[str, str]]:
    """Every (track, car) of the bundled tracks and cars."""
    from lapsim.io.track_catalog import track_names
    from lapsim.io.vehicle_files import preset_names

    return [(track, car) for track in track_names() for car in preset_names()]


def all_tracks_key(track: str, car: str) -> str:
    return f"{track} / {car}"


def lap_times(lap) -> dict:
    """What ``all_tracks.json`` keeps of a lap: its lap and sector times. [s]"""
    return {
        "lap_time_s": float(lap.lap_time),
        "sector_times_s": [float(t) for t in lap.sector_times],
    }


def compute_all_tracks() -> dict[str, dict]:
    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle
    from lapsim.simulate.lap import simulate_lap

    cases = all_tracks_cases()
    cars = {car: load_vehicle(car) for _, car in cases}
    return {
        all_tracks_key(track, car): lap_times(simulate_lap(load_track(track), cars[car]))
        for track, car in cases
    }


def compute(track: str, car: str, step: float) -> dict:
    from lapsim.io.track_catalog import load_track
    from lapsim.io.vehicle_files import load_vehicle
    from lapsim.simulate.lap import simulate_lap

    lap = simulate_lap(load_track(track, step=step), load_vehicle(car))
    trace_d = np.arange(0.0, lap.length, TRACE_STEP)
    return {
        "track": track,
        "car": car,
        "step_m": step,
        "lap_time_s": lap.lap_time,
        "sector_times_s": list(lap.sector_times),
        "length_m": lap.length,
        "speed_max_mps": float(lap.speed.max()),
        "speed_min_mps": float(lap.speed.min()),
        "gear_changes": int(np.count_nonzero(np.diff(lap.gear))),
        "trace_distance_m": trace_d.tolist(),
        "trace_speed_mps": np.interp(trace_d, lap.distance, lap.speed).tolist(),
    }


def main(argv: list[str] | None = None) -> None:
    import argparse

    from tests.regression.provenance import provenance

    parser = argparse.ArgumentParser(
        prog="python -m tests.regression.golden_runs",
        description="Regenerate the lap simulation's goldens.",
    )
    parser.add_argument(
        "--only",
        choices=("runs", "all_tracks"),
        help="only the runs of RUNS, or only all_tracks.json (default: both)",
    )
    only = parser.parse_args(argv).only
    GOLDEN.mkdir(exist_ok=True)
    command = "python -m tests.regression.golden_runs" + (f" --only {only}" if only else "")
    made = provenance(command)
    if only != "all_tracks":
        for track, car, step in RUNS:
            data = {**compute(track, car, step), "generated": made}
            (GOLDEN / golden_name(track, car)).write_text(json.dumps(data, indent=1) + "\n")
            print(f"{track} / {car}: {data['lap_time_s']:.3f} s")
    if only != "runs":
        runs = compute_all_tracks()
        ALL_TRACKS.write_text(json.dumps({"generated": made, "runs": runs}, indent=1) + "\n")
        print(f"{ALL_TRACKS.name}: {len(runs)} runs")


if __name__ == "__main__":
    main()
