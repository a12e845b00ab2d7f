"""Golden regression runs on real circuits, with explicit tolerances.

The stored figures come from ``tests/regression/golden_runs.py`` (each file's ``generated``
entry gives the command, commit, date and machine); a change beyond these tolerances is either
a bug or a deliberate model change (then regenerate and say why). The lap simulation has no
optimizer in it and takes the same path on every machine tried (see ``golden_runs.py``), so the
tolerances are for model details that should not move a figure, not for machines.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.regression.golden_runs import GOLDEN, RUNS, compute, golden_name

LAP_TIME_REL = 1e-3  # 0.1 % of the lap time
SECTOR_ABS_S = 0.05
SPEED_ABS_MPS = 0.5  # at every point of the 25 m trace
GEAR_CHANGES_ABS = 2


@pytest.mark.parametrize(("track", "car", "step"), RUNS)
def test_golden_run(track, car, step):
    ref = json.loads((GOLDEN / golden_name(track, car)).read_text())
    got = compute(track, car, step)
    assert got["length_m"] == pytest.approx(ref["length_m"], rel=1e-6)
    assert got["lap_time_s"] == pytest.approx(ref["lap_time_s"], rel=LAP_TIME_REL)
    assert got["sector_times_s"] == pytest.approx(ref["sector_times_s"], abs=SECTOR_ABS_S)
    assert got["speed_max_mps"] == pytest.approx(ref["speed_max_mps"], abs=SPEED_ABS_MPS)
    assert got["speed_min_mps"] == pytest.approx(ref["speed_min_mps"], abs=SPEED_ABS_MPS)
    assert abs(got["gear_changes"] - ref["gear_changes"]) <= GEAR_CHANGES_ABS
    diff = np.abs(np.asarray(got["trace_speed_mps"]) - np.asarray(ref["trace_speed_mps"]))
    assert diff.max() <= SPEED_ABS_MPS, f"speed differs by {diff.max():.2f} m/s"
