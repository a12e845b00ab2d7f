"""Every bundled track with every bundled car: runs, respects the bound, and gives the stored
lap and sector times.

Slow tier (about 10 s on 2 cores with a warm numba cache): run with ``make test-slow``.

The stored figures are ``golden/all_tracks.json``, one entry per track and car at the default
step, with how they were made (command, commit, date, machine) in its ``generated`` entry.
After a deliberate change of the physics, regenerate them together with the other goldens of
the lap simulation, and say in the commit why they moved:

    .venv/bin/python -m tests.regression.golden_runs                    # every golden
    .venv/bin/python -m tests.regression.golden_runs --only all_tracks  # this file's only

A new bundled track or car fails :func:`test_every_case_has_stored_figures` until then.

Tolerance, :data:`TIME_REL`: 1e-8 of the lap time, for the lap time and each sector time
(1 microsecond on a 100 s lap). For the same code and the same lock, what varies is the
machine: the lap simulation has no optimizer in it, and at commit 2cce58b on an Intel Xeon
(2 cores, KVM) all 144 runs gave the same figures to within 1.1e-9 s (the Subaru on
Oschersleben) and 2.0e-11 of the lap time (the Subaru on fsg), most of them bit for bit, with
OpenBLAS's default (SkylakeX), Haswell, Prescott and SandyBridge kernels, one BLAS thread,
NUMBA_CPU_NAME=generic and NumPy's loops at SSE4.2 (NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4
AVX512_ICL AVX512_SPR"). 1e-8 is 500 times the largest of these. The kernel's iterations add
nothing that a machine could tip over: the speed bound is solved to 1e-11 in v^2, and a flying
lap forced to one pass more gave the same figures bit for bit (six tracks and cars). A change
of the model moves lap times by far more (a tenth of a millisecond is already 1e-6 of a 100 s
lap): it fails here, and is a bug or a reason to regenerate.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from tests.regression.golden_runs import ALL_TRACKS, all_tracks_cases, all_tracks_key, lap_times

pytestmark = pytest.mark.slow

#: Tolerance of the stored lap and sector times, relative to the lap time (see the module
#: docstring for what it covers). [-]
TIME_REL = 1e-8
CASES = all_tracks_cases()


@functools.cache
def _car(name):
    return load_vehicle(name)


@functools.cache
def _stored() -> dict:
    return json.loads(ALL_TRACKS.read_text())["runs"]


def test_every_case_has_stored_figures():
    stored, wanted = set(_stored()), {all_tracks_key(t, c) for t, c in CASES}
    regenerate = "regenerate: python -m tests.regression.golden_runs --only all_tracks"
    assert not wanted - stored, f"not stored: {sorted(wanted - stored)}; {regenerate}"
    assert not stored - wanted, f"no longer bundled: {sorted(stored - wanted)}; {regenerate}"


@pytest.mark.parametrize(("track", "car"), CASES, ids=[all_tracks_key(*c) for c in CASES])
def test_every_track_with_every_car(track, car):
    vehicle = _car(car)
    lap = simulate_lap(load_track(track), vehicle)
    assert np.all(lap.speed <= lap.speed_bound * (1 + 1e-12))
    assert np.all(np.isfinite(lap.speed)) and np.all(lap.speed >= 0)
    assert np.all(lap.rpm <= vehicle.engine.rev_limit * 60 / (2 * np.pi) * (1 + 1e-9))
    assert np.all((lap.throttle >= 0) & (lap.throttle <= 1) & (lap.brake >= 0) & (lap.brake <= 1))
    assert np.abs(lap.accel_lat).max() < 6.5 * 9.81
    assert sum(lap.sector_times) == pytest.approx(lap.lap_time, rel=1e-12)
    ref = _stored().get(all_tracks_key(track, car))
    assert ref is not None, "no stored figures; see test_every_case_has_stored_figures"
    got = lap_times(lap)
    tol = TIME_REL * ref["lap_time_s"]
    assert got["lap_time_s"] == pytest.approx(ref["lap_time_s"], rel=0, abs=tol)
    assert got["sector_times_s"] == pytest.approx(ref["sector_times_s"], rel=0, abs=tol)


#: step [m] -> how far the Spielberg lap of the formula car may be from the lap at 0.25 m,
#: relative to it. Measured at commit 2cce58b: 1.7e-4, 1.2e-3, 1.8e-3 and 1.9e-2; the bounds
#: leave 2 to 6 times that, for model changes that do not change the discretisation. [-]
STEP_REL = {0.5: 1e-3, 1.0: 3e-3, 2.0: 5e-3, 5.0: 4e-2}


@functools.cache
def _spielberg_lap_time(step: float) -> float:
    return simulate_lap(load_track("Spielberg", step=step), _car("formula")).lap_time


@pytest.mark.parametrize("step", sorted(STEP_REL))
def test_lap_time_converges_with_the_step(step):
    fine = _spielberg_lap_time(0.25)
    assert _spielberg_lap_time(step) == pytest.approx(fine, rel=STEP_REL[step])
