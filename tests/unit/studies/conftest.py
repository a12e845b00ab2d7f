"""Fixtures of the study tests: the minimum-curvature line a study drives by default, computed
once per session for each (track, car) pair that needs it."""

from __future__ import annotations

import functools

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.studies.line import StudyLine, study_line


@functools.cache
def mincurv_line(track: str, car: str) -> StudyLine:
    """The default line of a study of the bundled ``car`` on the bundled ``track``."""
    return study_line(load_track(track), load_vehicle(car))
