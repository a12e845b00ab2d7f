"""Track: gates, transformed copies, validation and a property test."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lapsim.errors import TrackError
from lapsim.io.track_files import track_from_centerline
from lapsim.track.track import Track, find_folds


def ring(radius=100.0, n=400, w_left=4.0, w_right=6.0, name="ring"):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return Track(
        name=name,
        closed=True,
        step=2 * np.pi * radius / n,
        x=radius * np.cos(t),
        y=radius * np.sin(t),
        width_left=np.full(n, w_left),
        width_right=np.full(n, w_right),
        source="test",
        kind="circuit",
    )


def test_ring_geometry_and_derived_fields():
    track = ring()
    assert track.length == pytest.approx(2 * np.pi * 100, rel=1e-6)
    assert np.allclose(track.curvature, 0.01, rtol=1e-4)
    assert track.distance[0] == 0.0 and track.centerline is track.centerline
    assert track.left_boundary.shape == (400, 2)


def test_gate_points_lie_on_the_boundaries():
    track = ring()  # counter-clockwise: left is inside
    r = lambda p: np.hypot(p[:, 0], p[:, 1])  # noqa: E731
    assert np.allclose(r(track.gate_point(0.0)), 96.0)
    assert np.allclose(r(track.gate_point(1.0)), 106.0)
    assert np.allclose(track.gate_point(0.0), track.left_boundary)
    assert np.allclose(track.gate_point(1.0), track.right_boundary)
    assert np.allclose(r(track.gate_point(0.4)), 100.0)  # the reference line, widths 4 / 6
    lam = np.linspace(0, 1, len(track))
    assert np.allclose(r(track.gate_point(lam)), 96.0 + 10.0 * lam)


def test_gate_point_rejects_lam_outside_0_1():
    with pytest.raises(TrackError, match=r"lam must be in \[0, 1\], got 1.5 at s = 0.0 m"):
        ring().gate_point(1.5)


def test_line_through_gates_is_a_path():
    track = ring()
    inner = track.line(0.0, step=1.0)
    assert inner.closed and inner.length == pytest.approx(2 * np.pi * 96, rel=1e-6)
    assert np.allclose(inner.curvature, 1 / 96, rtol=1e-3)
    t = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    line = track.line_from_xy(101 * np.cos(t), 101 * np.sin(t))
    assert line.length == pytest.approx(2 * np.pi * 101, rel=1e-4)


def test_mirrored_flips_curvature_and_keeps_length():
    track = ring()
    mirror = track.mirrored()
    assert mirror.length == pytest.approx(track.length, rel=1e-12)
    assert np.allclose(mirror.curvature, -track.curvature)
    assert np.allclose(mirror.width_left, track.width_right)
    flip = np.array([1.0, -1.0])
    assert np.allclose(mirror.left_boundary, track.right_boundary * flip)
    assert np.allclose(mirror.right_boundary, track.left_boundary * flip)


def wobbly(n=500, w=5.0):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 200 + 20 * np.cos(3 * t) + 8 * np.sin(5 * t)
    return track_from_centerline(
        r * np.cos(t),
        r * np.sin(t),
        np.full(n, w),
        np.linspace(3, 6, n),
        closed=True,
        step=2.0,
        name="wobbly",
    )


def test_shifted_start_keeps_length_and_curvatures():
    track = wobbly()
    for shift in (track.length / len(track) * 7, 123.4, -50.0):
        moved = track.shifted_start(shift)
        assert len(moved) == len(track)
        assert moved.length == pytest.approx(track.length, rel=1e-5)
        assert np.quantile(moved.curvature, [0, 0.25, 0.5, 0.75, 1]) == pytest.approx(
            np.quantile(track.curvature, [0, 0.25, 0.5, 0.75, 1]), abs=2e-5
        )
        s0 = shift % track.length
        assert moved.x[0] == pytest.approx(np.interp(s0, track.distance, track.x), abs=0.05)
    whole = track.shifted_start(track.length / len(track) * 7)
    assert np.array_equal(whole.x, np.roll(track.x, -7))


def test_shifted_start_needs_a_closed_track():
    x = np.linspace(0, 100, 51)
    track = Track(
        name="line",
        closed=False,
        step=2.0,
        x=x,
        y=np.zeros_like(x),
        width_left=np.ones_like(x),
        width_right=np.ones_like(x),
    )
    with pytest.raises(TrackError, match="closed"):
        track.shifted_start(10.0)


def test_folding_boundary_names_the_distance():
    with pytest.raises(
        TrackError,
        match=r"track.csv: the left boundary folds at s = \d+\.\d m: "
        r"radius 4.1 m < width 5.2 m",
    ):
        n = 200
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        Track(
            name="tight",
            closed=True,
            step=0.1,
            x=4.1 * np.cos(t),
            y=4.1 * np.sin(t),
            width_left=np.full(n, 5.2),
            width_right=np.full(n, 1.0),
            label="track.csv",
        )


def test_tiny_folds_are_tolerated_and_listed():
    n = 400
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    radius = 50 + 0.05 * np.cos(40 * t)  # small wiggles: curvature spikes around 1/28 m^-1
    w_left = np.full(n, 30.0)
    track = Track(
        name="wiggly",
        closed=True,
        step=0.8,
        x=radius * np.cos(t),
        y=radius * np.sin(t),
        width_left=w_left,
        width_right=np.full(n, 2.0),
    )
    folds = find_folds(track)
    assert folds and all(f.side == "left" and f.depth < 0.1 * f.width for f in folds)


def test_overlapping_track_is_an_error():
    t = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    r = 50 * (1 + 0.4 * np.cos(2 * t))  # peanut, the waist is 60 m across
    with pytest.raises(TrackError, match=r"the left boundary crosses itself: the track at s = "):
        Track(
            name="peanut",
            closed=True,
            step=1.0,
            x=r * np.cos(t),
            y=r * np.sin(t),
            width_left=np.full(600, 31.0),
            width_right=np.full(600, 2.0),
        )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(width_left=-1.0), r"width_left must be > 0 m, got -1.0 at s = "),
        (dict(width_right=0.0), r"width_right must be > 0 m, got 0.0 at s = "),
        (dict(n=3), r"need at least 4 points, got 3"),
        (dict(x_nan=True), r"point 5: x, y must be finite"),
        (dict(repeat=True), r"points 5 and 6: repeated consecutive point"),
    ],
)
def test_constructor_validation(change, message):
    n = change.get("n", 20)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x, y = 50 * np.cos(t), 50 * np.sin(t)
    if change.get("x_nan"):
        x[4] = np.nan
    if change.get("repeat"):
        x[5], y[5] = x[4], y[4]
    wl = np.full(n, 3.0)
    wr = np.full(n, 3.0)
    if "width_left" in change:
        wl[2] = change["width_left"]
    if "width_right" in change:
        wr[2] = change["width_right"]
    with pytest.raises(TrackError, match=message):
        Track(name="c", closed=True, step=2.0, x=x, y=y, width_left=wl, width_right=wr)


@settings(max_examples=25, deadline=None)
@given(
    amps=st.lists(st.floats(-4.0, 4.0), min_size=4, max_size=4),
    phases=st.lists(st.floats(0.0, 2 * np.pi), min_size=4, max_size=4),
    shift=st.floats(0.0, 1.0),
)
def test_property_shifted_start_keeps_length(amps, phases, shift):
    n = 300
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    waves = enumerate(zip(amps, phases, strict=True))
    r = 120 + sum(a * np.cos((k + 2) * t + p) for k, (a, p) in waves)
    track = Track(
        name="loop",
        closed=True,
        step=2.5,
        x=r * np.cos(t),
        y=r * np.sin(t),
        width_left=np.full(n, 4.0),
        width_right=np.full(n, 4.0),
    )
    moved = track.shifted_start(shift * track.length)
    assert moved.length == pytest.approx(track.length, rel=1e-5)
    assert moved.mirrored().length == pytest.approx(moved.length, rel=1e-12)
