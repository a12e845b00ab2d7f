"""Centerline and boundary-point readers: every bundled file, header variants, errors."""

import numpy as np
import pytest

from lapsim.errors import TrackError
from lapsim.io.boundary_files import read_boundary_points_csv
from lapsim.io.track_catalog import data_path
from lapsim.io.track_files import read_centerline_csv

# Polyline lengths from racetrack-database/SOURCE.md [m]
RACETRACK_LENGTHS = {
    "Austin": 5508,
    "Budapest": 4377,
    "Catalunya": 4650,
    "Hockenheim": 4569,
    "IMS": 4022,
    "Melbourne": 5299,
    "MexicoCity": 4297,
    "Montreal": 4358,
    "Monza": 5790,
    "MoscowRaceway": 4063,
    "Norisring": 2296,
    "Nuerburgring": 5144,
    "Oschersleben": 3692,
    "Sakhir": 5406,
    "SaoPaulo": 4305,
    "Sepang": 5537,
    "Shanghai": 5445,
    "Silverstone": 5887,
    "Sochi": 5841,
    "Spielberg": 4315,
}
RACELINE_LENGTHS = {"Monza": 5758, "Silverstone": 5800, "Norisring": 2260}


def polyline_length(path, closed=True):
    """Piecewise-linear length as in SOURCE.md (closing segment included when closed)."""
    skip = 1 if "center_line" in str(path) else 0  # EPFL header has no '#'
    xy = np.loadtxt(path, delimiter=",", comments="#", skiprows=skip, usecols=(0, 1))
    pts = np.vstack([xy, xy[:1]]) if closed else xy
    return np.hypot(*np.diff(pts, axis=0).T).sum()


@pytest.mark.parametrize("name", sorted(RACETRACK_LENGTHS))
def test_racetrack_database_lengths(name):
    path = data_path(f"racetrack-database/tracks/{name}.csv")
    track = read_centerline_csv(path)
    assert track.closed and track.kind == "circuit" and track.step == 2.0
    assert track.length == pytest.approx(RACETRACK_LENGTHS[name], rel=0.015)
    assert track.length == pytest.approx(polyline_length(path), rel=0.015)
    raw = np.loadtxt(path, delimiter=",", comments="#")
    assert np.min(track.width) >= raw[:, 2:].sum(axis=1).min() - 1e-9


@pytest.mark.parametrize(
    ("name", "about"),
    [
        ("berlin_2018", 2300),
        ("modena_2019", 2000),
        ("handling_track", 600),
        ("rounded_rectangle", 300),
    ],
)
def test_tum_grto_tracks(name, about):
    path = data_path(f"tum-grto/{name}.csv")
    track = read_centerline_csv(path)
    assert track.closed
    assert track.length == pytest.approx(polyline_length(path), rel=0.015)
    assert track.length == pytest.approx(about, rel=0.06)  # SOURCE.md gives "about" values


@pytest.mark.parametrize(
    ("name", "closed", "length"),
    [
        ("fsds_default", True, 383),
        ("fsds_competition_1", True, 339),
        ("skidpad", False, 264),
        ("acceleration", False, 180),
    ],
)
def test_epfl_centerlines(name, closed, length):
    path = data_path(f"fsae-cones/epfl-track-database/{name}/{name}_center_line.csv")
    track = read_centerline_csv(path)
    assert track.closed is closed and track.kind == "fs" and track.step == 0.5
    assert track.length == pytest.approx(length, rel=0.015)
    assert track.length == pytest.approx(polyline_length(path, closed), rel=0.015)


def test_race_line_through_line_from_xy():
    for name, length in RACELINE_LENGTHS.items():
        track = read_centerline_csv(data_path(f"racetrack-database/tracks/{name}.csv"))
        xy = np.loadtxt(
            data_path(f"racetrack-database/racelines/{name}.csv"), delimiter=",", comments="#"
        )
        assert track.line_from_xy(xy[:, 0], xy[:, 1]).length == pytest.approx(length, rel=0.015)


def circle_rows(n=24, radius=40.0, w_right=3.0, w_left=4.0):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return [f"{radius * np.cos(a):.4f},{radius * np.sin(a):.4f},{w_right},{w_left}" for a in t]


def write(tmp_path, name, lines):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    "header", [None, "# x_m,y_m,w_tr_right_m,w_tr_left_m", "x,y,right_width,left_width"]
)
def test_header_variants(tmp_path, header):
    rows = circle_rows()
    track = read_centerline_csv(write(tmp_path, "c.csv", ([header] if header else []) + rows))
    assert track.closed and track.length == pytest.approx(2 * np.pi * 40, rel=1e-3)
    assert np.allclose(track.width_left, 4.0) and np.allclose(track.width_right, 3.0)


def test_header_names_decide_the_width_order(tmp_path):
    rows = circle_rows(w_right=4.0, w_left=3.0)  # written in left, right order below
    track = read_centerline_csv(
        write(tmp_path, "c.csv", ["x_m,y_m,w_tr_left_m,w_tr_right_m"] + rows)
    )
    assert np.allclose(track.width_left, 4.0) and np.allclose(track.width_right, 3.0)


def test_closed_detection(tmp_path):
    rows = circle_rows()
    repeated = read_centerline_csv(write(tmp_path, "r.csv", rows + rows[:1]))
    assert repeated.closed and repeated.length == pytest.approx(2 * np.pi * 40, rel=1e-3)
    line = [f"{x},{0.1 * x * x / 100},2,2" for x in range(0, 100, 5)]
    track = read_centerline_csv(write(tmp_path, "open.csv", line))
    assert not track.closed and track.x[-1] == pytest.approx(95.0)
    forced = read_centerline_csv(write(tmp_path, "c.csv", rows), closed=False)
    assert not forced.closed


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("1.0,abc,3,4", r"bad.csv row 6: y_m must be a number, got 'abc'"),
        ("1.0,2.0,,4", r"bad.csv row 6: w_tr_right_m is missing"),
        ("1.0,2.0,3", r"bad.csv row 6: expected 4 values"),
        ("1.0,2.0,3,-1.2", r"bad.csv row 6: w_tr_left_m must be > 0 m, got -1.2"),
        ("1.0,2.0,0,4", r"bad.csv row 6: w_tr_right_m must be > 0 m, got 0"),
        ("1.0,2.0,3,nan", r"bad.csv row 6: w_tr_left_m must be a finite number"),
    ],
)
def test_bad_cells_name_file_row_and_value(tmp_path, row, message):
    rows = ["# x_m,y_m,w_tr_right_m,w_tr_left_m"] + circle_rows()
    rows[5] = row
    with pytest.raises(TrackError, match=message):
        read_centerline_csv(write(tmp_path, "bad.csv", rows))


def test_too_few_points(tmp_path):
    with pytest.raises(TrackError, match=r"few.csv: need at least 4 data rows .*, got 3"):
        read_centerline_csv(write(tmp_path, "few.csv", circle_rows(3)))


def test_repeated_consecutive_points(tmp_path):
    rows = circle_rows()
    rows.insert(8, rows[7])
    with pytest.raises(TrackError, match=r"rep.csv rows 8 and 9: repeated consecutive point"):
        read_centerline_csv(write(tmp_path, "rep.csv", rows))


def test_folding_boundary_from_a_file(tmp_path):
    rows = circle_rows(n=64, radius=4.1, w_right=1.0, w_left=5.2)
    with pytest.raises(
        TrackError,
        match=r"track.csv: the left boundary folds at s = \d+\.\d m: "
        r"radius 4.1 m < width 5.2 m",
    ):
        read_centerline_csv(write(tmp_path, "track.csv", rows), step=0.2)


def test_missing_file(tmp_path):
    with pytest.raises(TrackError, match=r"nope.csv: file not found"):
        read_centerline_csv(tmp_path / "nope.csv")


def test_oval_boundary_points():
    track = read_boundary_points_csv(data_path("oval/oval.csv"))
    assert track.closed and track.kind == "circuit"
    assert 400 < track.length < 600
    assert track.width.min() >= 10.0 and track.width.max() <= 12.0 + 1e-6
    pairs = np.loadtxt(data_path("oval/oval.csv"), delimiter=",", skiprows=1)
    assert np.allclose(track.left_boundary[0], pairs[0, :2], atol=1e-6)
    assert np.allclose(track.right_boundary[0], pairs[0, 2:], atol=1e-6)


def test_six_pair_boundary_file(tmp_path):
    t = np.radians(np.arange(0, 360, 60))
    rows = ["x_left_m,y_left_m,x_right_m,y_right_m"] + [
        f"{18 * np.cos(a)},{18 * np.sin(a)},{22 * np.cos(a)},{22 * np.sin(a)}" for a in t
    ]
    track = read_boundary_points_csv(write(tmp_path, "six.csv", rows), step=0.5)
    assert track.closed and track.kind == "fs"
    assert track.length == pytest.approx(2 * np.pi * 20, rel=5e-3)  # 6-point spline: -0.2 %
    assert np.allclose(track.width_left, 2.0, atol=0.02) and np.allclose(
        track.width_right, 2.0, atol=0.02
    )
    r = np.hypot(*track.gate_point(0.0).T)
    assert np.allclose(r, 18.0, atol=0.1)  # gate_point(0) on the left boundary spline
    assert np.allclose(np.hypot(*track.gate_point(1.0).T), 22.0, atol=0.1)


def test_swapped_boundary_columns(tmp_path):
    t = np.radians(np.arange(0, 360, 60))
    rows = ["x_left_m,y_left_m,x_right_m,y_right_m"] + [
        f"{23 * np.cos(a)},{23 * np.sin(a)},{17 * np.cos(a)},{17 * np.sin(a)}" for a in t
    ]
    with pytest.raises(TrackError, match=r"swap.csv row 2: the left point lies right"):
        read_boundary_points_csv(write(tmp_path, "swap.csv", rows))
