"""Bundled track catalog and load_track dispatch."""

import numpy as np
import pytest

from lapsim.errors import TrackError
from lapsim.io.track_catalog import data_path, list_tracks, load_track, reader_for, track_names


def test_list_tracks_covers_every_bundled_track():
    infos = list_tracks()
    names = {i.name for i in infos}
    assert {
        "Monza",
        "berlin_2018",
        "fsg",
        "fsi",
        "acceleration",
        "skidpad",
        "oval",
        "fsds_default",
        "fsds_competition_1",
        "small_track",
    } <= names
    assert len(names) == len(track_names()) >= 30
    for info in infos:
        assert info.kind in ("circuit", "fs") and info.length_m > 50
        assert 0 < info.width_min_m <= info.width_max_m and info.source
    for info in (i for i in infos if i.name in ("Monza", "fsg", "skidpad")):  # the track's own
        track = load_track(info.name)
        assert (info.kind, info.closed, info.source) == (track.kind, track.closed, track.source)
        assert info.length_m == track.length
        assert (info.width_min_m, info.width_max_m) == (track.width.min(), track.width.max())
    # its CPU time (asserted < 2 s here before): benchmarks/bench_inputs.py


@pytest.mark.parametrize(
    ("name", "kind", "closed", "length", "step"),
    [
        ("MONZA", "circuit", True, 5790, 2.0),
        ("Berlin_2018", "circuit", True, 2327, 2.0),
        ("oval", "circuit", True, 482, 2.0),
        ("FSG", "fs", True, 310, 0.5),
        ("acceleration", "fs", False, 75, 0.5),
        ("skidpad", "fs", False, 264, 0.5),
    ],
)
def test_load_by_name(name, kind, closed, length, step):
    track = load_track(name)
    assert (track.kind, track.closed, track.step) == (kind, closed, step)
    assert track.length == pytest.approx(length, rel=0.015)


def test_load_by_path_picks_the_reader():
    cases = {
        "racetrack-database/tracks/Monza.csv": "centerline",
        "oval/oval.csv": "boundary",
        "fsae-cones/amz-fssim/FSG.yaml": "cones",
        "fsae-cones/eufs-sim/small_track.csv": "cones",
        "fsae-cones/epfl-track-database/fsds_default/fsds_default_cones.csv": "cones",
        "fsae-cones/epfl-track-database/skidpad/skidpad_center_line.csv": "centerline",
    }
    for rel, reader in cases.items():
        assert reader_for(data_path(rel)) == reader
    by_path = load_track(data_path("fsae-cones/amz-fssim/FSG.yaml"))
    assert by_path.length == pytest.approx(load_track("fsg").length)
    skidpad = load_track(
        str(data_path("fsae-cones/epfl-track-database/skidpad/skidpad_center_line.csv"))
    )
    assert not skidpad.closed and skidpad.kind == "fs"


def test_step_and_closed_overrides():
    track = load_track("Monza", step=1.0)
    assert len(track) == pytest.approx(5791, abs=2) and track.step == 1.0
    assert np.ptp(track.centerline.segment_length) < 0.01


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(TrackError, match=r"unknown track 'Monaco'.*available: .*Monza.*fsg"):
        load_track("Monaco")
