"""One physics, one lap time: ``mintime``'s optimal-control lap against the lap simulation of
its own line, on every bundled circuit with the TUM research car, and for the cars with a
gearbox (the STI: six gears, 0.35 s shifts, throttle and turbo lag; the FSAE car: six gears,
0.25 s shifts, throttle lag) on Monza, Norisring, the oval and fsg.

The point-mass model states the lap simulation's physics as constraints, so the two laps
differ only by discretization (the optimal control's trapezoidal rule on its grid, the lap
simulation's steps): within 0.5 %. The load-transfer model is a double track with yaw inertia
and Magic-Formula tyres, which the lap simulation's quasi-steady four-wheel model approximates
(the same loads, tyres, yaw-moment split of the lateral force, wheel shares of brake and drive
forces and slip drag, without the transients): within 1 %. TUM's margin (0.7 m a side) and the
default grids. 1.5 s (rounded_rectangle) to 78 s (Monza, load transfer) a run on 2 cores (all
50 circuit runs 22 minutes, measured while other jobs ran), so the slow tier; ``-rA`` prints
the figures of every run.

The cars with a gearbox: the optimal control drives the schedule of the lap simulation of its
line, round after round until the schedule repeats (``docs/methods/mintime.md``), within 1 %
of the lap simulation, lapsim's default margin. One cheap case, the STI on the oval (one
round, no shift: the throttle and turbo lag alone), runs in the default tier.
"""

from __future__ import annotations

import pytest

from lapsim.io.track_catalog import list_tracks, load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line

CIRCUITS = [t.name for t in list_tracks() if t.kind == "circuit"]
TOLERANCE = {"point_mass": 0.005, "load_transfer": 0.01}
#: Track steps other than the default. handling_track (TUM's 623 m test track of hairpins,
#: radius down to 10 m) is driven at 0.5 m: the lap simulation's first-order steps are
#: optimistic on tight corners, 0.7 % at 2 m there against 0.24 % at 0.5 m (36.92, 37.10 s
#: for the point mass's line, whose optimal control lap is 37.19 s).
TRACK_STEP = {"handling_track": 0.5}
#: Wider tolerances, each with its reason. On handling_track the double track is 1.6 %
#: slower than the quasi-steady lap simulation of its line: it has to build and reverse its
#: yaw rate between hairpins (yaw inertia), which the lap simulation has no state for; the
#: steering lock is not it (the same 1.6 % with 0.8 rad instead of 0.35).
WIDER = {("handling_track", "load_transfer"): 0.02}
#: TUM's published minimum-time lap of its research car on berlin_2018. [s]
TUM_BERLIN = 85.8
MARGIN = 0.7


#: The cars with a gearbox and the tracks of their agreement cases.
GEARBOX_CARS = ["subaru-wrx-sti-2010", "fsae"]
GEARBOX_TRACKS = ["Monza", "Norisring", "oval", "fsg"]
#: Their tolerance, as the issue asks. [-]
GEARBOX_TOLERANCE = 0.01


@pytest.fixture(scope="module")
def research_car():
    return load_vehicle("tum-research-car")


def _run(track, car, model, margin=MARGIN):
    circuit = load_track(track, step=TRACK_STEP.get(track))
    result = optimize_line(circuit, car, "mintime", margin=margin, model=model)
    ocp, sim = result.diagnostics.lap_time_ocp, result.lap_time
    d = result.diagnostics
    print(
        f"{track} {car.name} {model}: optimal control {ocp:.3f} s, lap simulation {sim:.3f} s, "
        f"{100 * (ocp - sim) / sim:+.2f} %, {result.status}, {d.rounds} rounds "
        f"({d.schedule}), {d.shifts} shifts, {d.ipopt_iterations} IPOPT iterations"
    )
    return result, ocp, sim


@pytest.mark.slow
@pytest.mark.parametrize("model", list(TOLERANCE))
@pytest.mark.parametrize("track", CIRCUITS)
def test_optimal_control_and_lap_simulation_agree(track, model, research_car):
    result, ocp, sim = _run(track, research_car, model)
    assert result.status == "converged", result.message
    assert ocp == pytest.approx(sim, rel=WIDER.get((track, model), TOLERANCE[model]))


@pytest.mark.slow
@pytest.mark.parametrize("track", GEARBOX_TRACKS)
@pytest.mark.parametrize("car", GEARBOX_CARS)
def test_optimal_control_and_lap_simulation_agree_with_a_gearbox(car, track):
    result, ocp, sim = _run(track, load_vehicle(car), "point_mass", margin=None)
    assert result.status == "converged", result.message
    assert result.diagnostics.schedule in ("stable", "cycle"), result.message
    assert ocp == pytest.approx(sim, rel=GEARBOX_TOLERANCE)
    assert result.diagnostics.ocp_gap == pytest.approx(ocp - sim, abs=1e-9)


def test_the_sti_on_the_oval_agrees_with_its_lap_simulation():
    # the default tier's case: no shift on the oval, the throttle and turbo lag alone (before
    # the optimal control drove the gearbox, 19.41 s against 19.65 s: 1.2 %)
    result, ocp, sim = _run("oval", load_vehicle("subaru-wrx-sti-2010"), "point_mass", None)
    assert result.status == "converged", result.message
    assert result.diagnostics.shifts == 0
    assert ocp == pytest.approx(sim, rel=0.002)


@pytest.mark.slow
@pytest.mark.parametrize("model", list(TOLERANCE))
def test_berlin_is_within_two_percent_of_tums_run(model, research_car):
    _, ocp, sim = _run("berlin_2018", research_car, model)
    assert ocp == pytest.approx(TUM_BERLIN, rel=0.02)
    assert sim == pytest.approx(TUM_BERLIN, rel=0.02)
