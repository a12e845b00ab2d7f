"""Spline geometry: circles, seams, uniform resampling, signs."""

import numpy as np
import pytest

from lapsim.track import geometry
from lapsim.track.path import Path

R = 50.0


def circle(n, radius=R, clockwise=False):
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    sign = -1.0 if clockwise else 1.0
    return radius * np.cos(t), sign * radius * np.sin(t)


def test_circle_from_8_points_periodic_spline():
    # A cubic spline through 8 points is 0.06 % short and its curvature ripples by 6 %
    # (interpolation error ~ h^4 in position, ~ h^2 in curvature); the total turning is exact.
    path = Path.from_points(*circle(8), closed=True, step=1.0)
    assert path.length == pytest.approx(2 * np.pi * R, rel=1e-3)
    assert np.allclose(path.curvature, 1 / R, rtol=0.06)
    turning = np.sum(path.curvature * path.segment_length)
    assert turning == pytest.approx(2 * np.pi, rel=1e-5)


def test_circle_length_to_1e5_from_32_points():
    path = Path.from_points(*circle(32), closed=True, step=0.5)
    assert path.length == pytest.approx(2 * np.pi * R, rel=1e-5)


def test_circle_curvature_to_1e4_from_200_points():
    path = Path.from_points(*circle(200), closed=True, step=0.5)
    assert np.allclose(path.curvature, 1 / R, rtol=1e-4)
    assert path.length == pytest.approx(2 * np.pi * R, rel=1e-5)


def test_clockwise_circle_has_negative_curvature():
    path = Path.from_points(*circle(64, clockwise=True), closed=True, step=1.0)
    assert np.all(path.curvature < 0)
    assert np.allclose(path.curvature, -1 / R, rtol=1e-3)


def test_closed_spline_derivatives_match_at_the_seam():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    r = 30 + rng.uniform(-3, 3, t.size)
    spline = geometry.fit_spline(np.column_stack([r * np.cos(t), r * np.sin(t)]), closed=True)
    t0, t1 = spline.x[0], spline.x[-1]
    for order in (0, 1, 2):
        assert np.allclose(spline(t0, order), spline(t1, order), atol=1e-9)


def test_resampled_step_is_uniform_from_irregular_points():
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0, 2 * np.pi, 25))
    x, y = 80 * np.cos(t) + 10 * np.sin(3 * t), 40 * np.sin(t)
    path = Path.from_points(x, y, closed=True, step=2.0)
    seg = path.segment_length
    assert np.ptp(seg) / seg.mean() < 1e-3  # spec: uniform to better than 1 %
    assert len(seg) == len(path.x) == round(path.length / 2.0)  # the count the step gives
    # spacing length / round(length / step): within half a station over the length of 2 m
    assert seg.mean() == pytest.approx(2.0, rel=0.5 / len(seg))
    # the stations are uniform in the spline's own arc length (to ~1e-9)
    spline = geometry.fit_spline(np.column_stack([x, y]), closed=True)
    res = geometry.resample_spline(spline, 2.0, closed=True)
    fine = geometry.resample_spline(spline, 0.001, closed=True)
    fx = np.interp(res.distance, fine.distance, fine.points[:, 0])
    fy = np.interp(res.distance, fine.distance, fine.points[:, 1])
    assert np.allclose(np.column_stack([fx, fy]), res.points, atol=1e-5)
    assert np.ptp(np.diff(res.distance)) < 1e-9


def test_open_path_runs_exactly_between_the_end_points():
    x = np.array([0.0, 10.0, 25.0, 30.0, 41.0])
    y = np.array([0.0, 3.0, -2.0, 5.0, 4.0])
    path = Path.from_points(x, y, closed=False, step=1.0)
    assert (path.x[0], path.y[0]) == (0.0, 0.0)
    assert path.x[-1] == pytest.approx(41.0, abs=1e-9) and path.y[-1] == pytest.approx(
        4.0, abs=1e-9
    )
    assert len(path.segment_length) == len(path.x) - 1
    assert np.ptp(path.segment_length) / path.segment_length.mean() < 1e-3


def test_heading_and_left_normal_on_a_ccw_circle():
    path = Path.from_points(*circle(64), closed=True, step=1.0)
    angle = np.arctan2(path.y, path.x)
    assert np.allclose(np.cos(path.heading - angle - np.pi / 2), 1.0, atol=1e-6)
    centre_dir = -path.points / np.hypot(path.x, path.y)[:, None]
    assert np.allclose(path.normal, centre_dir, atol=1e-4)  # left normal points to the centre


def test_distance_along_rays_to_a_circle():
    ring = np.column_stack(circle(4000, radius=10.0))
    origins = np.zeros((5, 2)) + [[1.0, 0.0]]
    angles = np.linspace(0, 2 * np.pi, 5, endpoint=False)
    dirs = np.column_stack([np.cos(angles), np.sin(angles)])
    d = geometry.distance_along_rays(origins, dirs, ring, closed=True)
    ox = 1.0
    expected = -ox * np.cos(angles) + np.sqrt(100 - (ox * np.sin(angles)) ** 2)
    assert np.allclose(d, expected, atol=1e-4)
