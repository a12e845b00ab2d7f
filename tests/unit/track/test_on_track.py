"""Placing points on a track and refusing lines that leave it or do not run it (hand-made)."""

from __future__ import annotations

import numpy as np
import pytest

from lapsim.errors import TrackError
from lapsim.track.on_track import check_line, place_points
from lapsim.track.track import Track

R, HALF = 50.0, 4.0  # ring radius and half-width [m]


@pytest.fixture(scope="module")
def ring() -> Track:
    t = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    return Track(
        "ring", True, 1.0, R * np.cos(t), R * np.sin(t), np.full(300, HALF), np.full(300, HALF)
    )


@pytest.fixture(scope="module")
def strip() -> Track:
    x = np.linspace(0.0, 100.0, 101)
    return Track("strip", False, 1.0, x, np.zeros(101), np.full(101, 2.0), np.full(101, 2.0))


def circle(radius: float, n: int = 200, turns: float = 1.0, start: float = 0.0) -> np.ndarray:
    t = start + np.linspace(0, 2 * np.pi * turns, n, endpoint=False)
    return np.column_stack([radius * np.cos(t), radius * np.sin(t)])


def test_offsets_and_distances_on_a_ring(ring):
    # counter-clockwise ring: the left (inside) is towards the centre
    place = place_points(ring, [[R, 0.0], [0.0, R - 3.0], [-R - 6.0, 0.0]])
    assert place.offset == pytest.approx([0.0, 3.0, -6.0], abs=0.01)
    assert place.outside == pytest.approx([0.0, 0.0, 2.0], abs=0.01)
    assert list(place.side) == ["", "", "right"]
    assert place.s[1] == pytest.approx(0.5 * np.pi * R, rel=1e-3)


def test_a_line_inside_the_track_is_accepted(ring):
    check_line(ring, circle(R - 2.0))
    check_line(ring, circle(R + 3.9, 37))  # sparse points are fine while they stay on


def test_the_first_point_off_is_named_with_its_distance(ring):
    line = circle(R)
    line[17] *= (R + HALF + 1.25) / R
    with pytest.raises(
        TrackError,
        match=r"my.csv: point 18 at \(.*\) is 1.25 m outside the "
        r"track \(beyond the right boundary at s = .* m\)",
    ):
        check_line(ring, line, label="my.csv")


def test_a_small_excursion_within_the_tolerance_is_accepted(ring):
    # 0.5 m, or 10 % of the width if more: 0.8 m on this 8 m wide ring
    check_line(ring, circle(R + HALF + 0.75))
    with pytest.raises(TrackError, match=r"0.85 m outside .* by at most 0.8 m there"):
        check_line(ring, circle(R + HALF + 0.85))
    check_line(ring, circle(R + HALF + 0.3), tolerance=0.0)  # the share still applies


def test_a_line_far_away_is_refused_at_its_first_point(ring):
    with pytest.raises(TrackError, match=r"point 1 .* outside the track"):
        check_line(ring, circle(R) + 1000.0)


def test_a_spline_swinging_off_between_points_names_them(ring):
    pts = circle(R, 200)
    driven = circle(R, 400)
    driven[103] *= (R + HALF + 2.0) / R  # as if the spline bulged between points 52 and 53
    with pytest.raises(TrackError, match=r"the spline between points 52 and 53"):
        check_line(ring, pts, driven)


def test_a_short_piece_does_not_cover_the_course(ring):
    with pytest.raises(
        TrackError,
        match=r"does not run the whole course: it covers 3[89] m of the "
        r"track's 314 m",
    ):
        check_line(ring, circle(R, 50, turns=0.125))


def test_backwards_and_twice_round_are_refused(ring):
    with pytest.raises(TrackError, match="backwards"):
        check_line(ring, circle(R)[::-1])
    with pytest.raises(TrackError, match="goes round the track 2 times"):
        check_line(ring, circle(R, 400, turns=2.0))


def test_open_course_must_run_start_to_finish(strip):
    x = np.linspace(0.0, 100.0, 50)
    check_line(strip, np.column_stack([x, np.full(50, 1.5)]))
    with pytest.raises(TrackError, match="does not run the whole course"):
        check_line(strip, np.column_stack([x[:10], np.zeros(10)]))
    with pytest.raises(TrackError, match="beyond the end of the course"):
        check_line(strip, np.column_stack([x + 5.0, np.zeros(50)]))


@pytest.mark.parametrize("name", ["Austin", "Monza", "Sochi"])
def test_published_racing_lines_lie_on_their_tracks(name):
    from lapsim.io.line_files import read_line
    from lapsim.io.track_catalog import data_path, load_track
    from lapsim.track.path import Path

    track = load_track(name)
    data = read_line(data_path(f"racetrack-database/racelines/{name}.csv"))
    points = np.column_stack([data["x"], data["y"]])
    driven = Path.from_points(points[:, 0], points[:, 1], track.closed, track.step)
    check_line(track, points, driven.points, label=name)
