"""Cone maps: bundled layouts, order independence and maps that cannot be paired."""

import numpy as np
import pytest
import yaml

from lapsim.errors import TrackError
from lapsim.io.cones import read_cone_map, read_cone_track
from lapsim.io.track_catalog import data_path

AMZ = "fsae-cones/amz-fssim"
EPFL = "fsae-cones/epfl-track-database"
EUFS = "fsae-cones/eufs-sim"


def test_fsg_closed_about_310_m():
    track = read_cone_track(data_path(f"{AMZ}/FSG.yaml"))
    assert track.closed and track.kind == "fs" and track.step == 0.5
    assert track.length == pytest.approx(310, rel=0.02)  # boundaries 322 m / 296 m
    assert track.width.min() > 3.0 and track.width.max() < 5.5
    assert np.hypot(track.x[0] - 6.0, track.y[0]) < 0.3  # starts at the timing line
    assert track.heading[0] == pytest.approx(0.0, abs=0.1)  # the car's start pose heading


def test_fsi_closed():
    track = read_cone_track(data_path(f"{AMZ}/FSI.yaml"))
    assert track.closed and track.length == pytest.approx(0.5 * (230 + 205), rel=0.02)


@pytest.mark.parametrize(
    ("path", "length"),
    [
        (f"{AMZ}/acceleration.yaml", 75.0),
        (f"{EPFL}/acceleration/acceleration_cones.csv", 75.0),
        (f"{EUFS}/acceleration.csv", 75.25),  # big orange start gate at x = -50 and -50.5 m
    ],
)
def test_acceleration_is_open_between_the_timing_lines(path, length):
    track = read_cone_track(data_path(path))
    assert not track.closed
    assert track.length == pytest.approx(length, abs=0.02)
    assert np.abs(track.curvature).max() < 1e-6


def test_amz_acceleration_uses_tk_device():
    track = read_cone_track(data_path(f"{AMZ}/acceleration.yaml"))
    assert (track.x[0], track.x[-1]) == (
        pytest.approx(0.0, abs=1e-6),
        pytest.approx(75.0, abs=1e-6),
    )
    assert np.allclose(track.width_left, 1.9) and np.allclose(track.width_right, 1.9)


@pytest.mark.parametrize("name", ["fsds_default", "fsds_competition_1"])
def test_epfl_cones_agree_with_their_centerline(name):
    track = read_cone_track(data_path(f"{EPFL}/{name}/{name}_cones.csv"))
    center = np.loadtxt(
        data_path(f"{EPFL}/{name}/{name}_center_line.csv"), delimiter=",", skiprows=1
    )
    poly = np.hypot(*np.diff(np.vstack([center[:, :2], center[:1, :2]]), axis=0).T).sum()
    assert track.closed and track.length == pytest.approx(poly, rel=0.015)
    assert track.width.min() > 3.2 and track.width.max() < 3.6


def test_eufs_small_track():
    track = read_cone_track(data_path(f"{EUFS}/small_track.csv"))
    assert track.closed and track.length == pytest.approx(0.5 * (139 + 161), rel=0.02)


def test_cone_order_in_the_file_does_not_matter(tmp_path):
    source = data_path(f"{AMZ}/FSG.yaml")
    data = yaml.safe_load(source.read_text())
    rng = np.random.default_rng(1)
    for key in ("cones_left", "cones_right"):
        data[key] = [data[key][i] for i in rng.permutation(len(data[key]))]
    shuffled = tmp_path / "FSG.yaml"
    shuffled.write_text(yaml.safe_dump(data))
    a, b = read_cone_track(source), read_cone_track(shuffled)
    assert b.length == pytest.approx(a.length, rel=1e-9)
    assert np.allclose(a.x, b.x) and np.allclose(a.width_left, b.width_left)


def eufs(tmp_path, blue, yellow, extra=()):
    lines = ["tag,x,y,direction,x_variance,y_variance,xy_covariance"]
    lines += [f"blue,{x},{y},0,0.01,0.01,0.0" for x, y in blue]
    lines += [f"yellow,{x},{y},0,0.01,0.01,0.0" for x, y in yellow]
    lines += list(extra)
    path = tmp_path / "map.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def ring_cones(radius, n):
    """Cones on a circle centred at (0, 20 m), starting at its bottom, counter-clockwise."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False) + 0.01
    return list(zip(radius * np.sin(t), 20 - radius * np.cos(t), strict=True))


def test_synthetic_ring_of_cones(tmp_path):
    track = read_cone_track(eufs(tmp_path, ring_cones(18.0, 30), ring_cones(22.0, 36)))
    assert track.closed and track.length == pytest.approx(2 * np.pi * 20, rel=0.005)
    assert np.allclose(track.width_left, 2.0, atol=0.05) and np.all(track.curvature > 0)


def test_one_side_with_too_few_cones(tmp_path):
    path = eufs(tmp_path, [(0, 1.5), (5, 1.5)], [(x, -1.5) for x in range(0, 50, 5)])
    with pytest.raises(
        TrackError,
        match=r"map.csv: cannot pair the sides: need at least 3 blue "
        r"\(left\) and 3 yellow \(right\) cones, got 2 blue",
    ):
        read_cone_track(path)


def test_a_stray_cone_stops_the_chain(tmp_path):
    blue = [(x, 1.5) for x in range(0, 50, 5)] + [(200.0, 80.0)]
    path = eufs(tmp_path, blue, [(x, -1.5) for x in range(0, 50, 5)])
    with pytest.raises(
        TrackError,
        match=r"map.csv: cannot order the blue \(left\) cones into one "
        r"chain: it stops after 10 of 11 cones",
    ):
        read_cone_track(path)


def test_a_chain_that_jumps_across_the_track(tmp_path):
    blue = [(x, 1.5) for x in range(0, 25, 5)] + [(x, -3.0) for x in range(25, 50, 5)]
    path = eufs(tmp_path, blue, [(x, -1.5) for x in range(0, 50, 5)])
    with pytest.raises(
        TrackError,
        match=r"map.csv: cannot pair the sides: the ordered blue and "
        r"yellow cone chains cross each other",
    ):
        read_cone_track(path)


def test_non_numeric_cone_coordinate(tmp_path):
    path = eufs(
        tmp_path,
        [(x, 1.5) for x in range(0, 50, 5)],
        [(x, -1.5) for x in range(0, 50, 5)],
        extra=["blue,abc,1.5,0,0.01,0.01,0.0"],
    )
    with pytest.raises(TrackError, match=r"map.csv row 22: x must be a number, got 'abc'"):
        read_cone_map(path)


def test_yaml_without_cone_keys(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("cones: []\n")
    with pytest.raises(TrackError, match=r"bad.yaml: expected the keys cones_left and cones_right"):
        read_cone_map(path)


@pytest.mark.parametrize(
    "path",
    [
        f"{AMZ}/FSG.yaml",
        f"{AMZ}/FSI.yaml",
        f"{AMZ}/acceleration.yaml",
        f"{AMZ}/skidpad.yaml",
        f"{EPFL}/fsds_default/fsds_default_cones.csv",
        f"{EPFL}/fsds_competition_1/fsds_competition_1_cones.csv",
        f"{EPFL}/acceleration/acceleration_cones.csv",
        f"{EPFL}/skidpad/skidpad_cones.csv",
        f"{EUFS}/small_track.csv",
        f"{EUFS}/acceleration.csv",
        f"{EUFS}/skidpad.csv",
    ],
)
def test_every_bundled_cone_map_parses(path):
    cones = read_cone_map(data_path(path))
    assert len(cones.blue) >= 14 and len(cones.yellow) >= 14 and len(cones.big_orange) >= 4


@pytest.mark.parametrize(
    "path", [f"{AMZ}/skidpad.yaml", f"{EUFS}/skidpad.csv", f"{EPFL}/skidpad/skidpad_cones.csv"]
)
def test_figure_eight_cone_maps_are_refused_with_a_track_error(path):
    # A skidpad's cones do not form one left and one right chain; use the EPFL centerline.
    with pytest.raises(TrackError, match=r"skidpad"):
        read_cone_track(data_path(path))
