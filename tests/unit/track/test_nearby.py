"""Grid neighbour searches against SciPy's k-d tree, and the track checks built on them."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lapsim.io.track_catalog import load_track
from lapsim.track.nearby import nearest_point, pairs_within
from lapsim.track.on_track import place_points
from lapsim.track.track import _crossings


def _clouds():
    rng = np.random.default_rng(11)
    t = np.linspace(0, 2 * np.pi, 900, endpoint=False)
    ring = np.column_stack([300 * np.cos(t), 120 * np.sin(t) + 20 * np.sin(5 * t)])
    yield "uniform", rng.uniform(-50, 50, (400, 2)), rng.uniform(-60, 60, (300, 2))
    yield "clustered", rng.normal(0, 1, (300, 2)) * [1, 30], rng.normal(0, 2, (200, 2))
    yield "line", ring, ring + rng.normal(0, 5, ring.shape)
    yield "far apart", rng.uniform(0, 1, (50, 2)), rng.uniform(1e5, 1e5 + 1, (40, 2))
    yield "offset coordinates", ring + [4.5e5, 5.7e6], ring[::3] + [4.5e5, 5.7e6]


@pytest.mark.parametrize("radius", [0.5, 3.0, 40.0])
def test_pairs_within_matches_the_kd_tree(radius):
    for name, a, b in _clouds():
        got = set(zip(*pairs_within(a, b, radius), strict=True))
        coo = cKDTree(a).sparse_distance_matrix(cKDTree(b), radius, output_type="ndarray")
        want = set(zip(coo["i"].tolist(), coo["j"].tolist(), strict=True))
        # pairs at the radius to rounding may fall either way; there are none in these clouds
        assert got == want, name


def test_pairs_within_are_ordered():
    _, a, b = next(_clouds())
    i, j = pairs_within(a, b, 10.0)
    assert len(i) > 100
    assert np.all((np.diff(i) > 0) | ((np.diff(i) == 0) & (np.diff(j) > 0)))


def test_nearest_point_matches_the_kd_tree():
    for name, points, queries in _clouds():
        _, want = cKDTree(points).query(queries)
        np.testing.assert_array_equal(nearest_point(points, queries), want, err_msg=name)


def test_nearest_point_edge_cases():
    assert nearest_point([[1.0, 1.0]], [[5.0, 5.0], [0.0, 0.0]]).tolist() == [0, 0]
    assert nearest_point([[0.0, 0.0], [2.0, 0.0]], np.zeros((0, 2))).shape == (0,)
    # equally near: the lower index
    assert nearest_point([[0.0, 0.0], [2.0, 0.0], [1.0, 5.0]], [[1.0, 0.0]]).tolist() == [0]


def _crossings_brute_force(a, b, closed):
    a1 = np.roll(a, -1, axis=0) if closed else a[1:]
    b1 = np.roll(b, -1, axis=0) if closed else b[1:]
    a0, b0 = a[: len(a1)], b[: len(b1)]
    i, j = (g.ravel() for g in np.meshgrid(np.arange(len(a0)), np.arange(len(b0)), indexing="ij"))

    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    hit = (orient(a0[i], a1[i], b0[j]) * orient(a0[i], a1[i], b1[j]) < 0) & (
        orient(b0[j], b1[j], a0[i]) * orient(b0[j], b1[j], a1[i]) < 0
    )
    return i[hit], j[hit]


@pytest.mark.parametrize("closed", [True, False])
def test_crossings_are_every_crossing_pair(closed):
    rng = np.random.default_rng(4)
    found = 0
    for _ in range(5):
        a = np.cumsum(rng.normal(0, 1, (150, 2)), axis=0)  # random walks cross often
        b = np.cumsum(rng.normal(0, 1, (120, 2)), axis=0)
        for p, q in ((a, a), (a, b)):
            got = _crossings(p, q, closed)
            want = _crossings_brute_force(p, q, closed)
            found += len(want[0])
            np.testing.assert_array_equal(np.column_stack(got), np.column_stack(want))
    assert found > 500


def test_place_points_on_a_bundled_track():
    track = load_track("Monza")
    rng = np.random.default_rng(2)
    ref = track.centerline.points
    pts = ref[rng.integers(0, len(ref), 500)] + rng.normal(0, 8, (500, 2))
    place = place_points(track, pts)
    # the foot point is on the segment next to the nearest station (as with the k-d tree)
    _, nearest = cKDTree(ref).query(pts)
    np.testing.assert_array_equal(nearest_point(ref, pts), nearest)
    foot = np.interp(place.s, track.distance, np.arange(len(ref)), period=track.length)
    assert np.all(np.abs((foot - nearest + len(ref) / 2) % len(ref) - len(ref) / 2) <= 1.0)
