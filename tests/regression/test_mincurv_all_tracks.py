"""The minimum-curvature line beats the centerline on every bundled real circuit.

The 20 racetrack-database circuits and the 4 TUM tracks with each full-size car preset, and
the closed Formula Student courses with the FS car, at the default step (2 m for circuits,
0.5 m for FS courses). Not the open courses: on the skidpad the two lap times differ by a few
hundredths of a second (``docs/methods/mincurv.md``), too little to test; on the acceleration
runs both are the same straight line.

Slow (about 45 s): run with ``make test-slow``.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lapsim.io.track_catalog import list_tracks, load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line
from lapsim.optimize.common import lambda_limits

pytestmark = pytest.mark.slow

RACETRACK_DATABASE = tuple(t.name for t in list_tracks() if "racetrack-database" in t.source)
TUM = ("berlin_2018", "modena_2019", "handling_track", "rounded_rectangle")
CARS = ("subaru-wrx-sti-2010", "formula", "tum-research-car")
FS_CLOSED = (
    "fsg",
    "fsi",
    "small_track",
    "fsds_default",
    "fsds_default_centerline",
    "fsds_competition_1",
    "fsds_competition_1_centerline",
)
CASES = [(track, car) for track in RACETRACK_DATABASE + TUM for car in CARS]
CASES += [(track, "fsae") for track in FS_CLOSED]


@functools.cache
def _track(name):
    return load_track(name)


@functools.cache
def _car(name):
    return load_vehicle(name)


@pytest.mark.parametrize("track, car", CASES, ids=[f"{t}-{c}" for t, c in CASES])
def test_mincurv_beats_the_centerline(track, car):
    trk, vehicle = _track(track), _car(car)
    base = optimize_line(trk, vehicle, "centerline")
    res = optimize_line(trk, vehicle, "mincurv")
    assert res.success, res.message
    assert res.lap_time < base.lap_time
    lo, hi = lambda_limits(trk, vehicle)
    assert np.all(res.lam >= lo - 1e-9) and np.all(res.lam <= hi + 1e-9)
