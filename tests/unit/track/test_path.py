"""Path: analytic arrays, derived fields and input errors."""

import dataclasses

import numpy as np
import pytest

from lapsim.errors import TrackError
from lapsim.track.path import Path


def test_from_arrays_analytic_circle_is_exact():
    n, radius = 360, 25.0
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    path = Path.from_arrays(
        radius * np.cos(t), radius * np.sin(t), np.full(n, 1 / radius), closed=True
    )
    assert path.length == pytest.approx(2 * np.pi * radius, rel=1e-12)
    assert path.segment_length.shape == (n,)
    assert path.distance[0] == 0.0 and path.distance.shape == (n,)
    assert np.allclose(np.diff(np.unwrap(path.heading)), 2 * np.pi / n)


def test_open_path_shapes_and_length():
    x = np.arange(0.0, 11.0)
    path = Path.from_arrays(x, np.zeros_like(x), np.zeros_like(x), closed=False)
    assert path.segment_length.shape == (10,)
    assert path.length == pytest.approx(10.0)
    assert path.distance[-1] == pytest.approx(10.0)


def test_path_is_immutable():
    path = Path.from_points([0, 10, 10, 0], [0, 0, 10, 10], closed=True, step=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        path.closed = False
    with pytest.raises(ValueError):
        path.x[0] = 1.0


def test_closed_path_drops_a_repeated_first_point():
    t = np.linspace(0, 2 * np.pi, 33)  # includes the end point again
    path = Path.from_points(10 * np.cos(t), 10 * np.sin(t), closed=True, step=0.5)
    assert path.length == pytest.approx(2 * np.pi * 10, rel=1e-4)


def test_repeated_consecutive_points_are_an_error():
    with pytest.raises(TrackError, match=r"points 2 and 3: repeated consecutive point"):
        Path.from_points([0, 1, 1, 2, 3], [0, 0, 0, 1, 1], closed=False, step=0.5)


def test_bad_inputs_name_the_problem():
    with pytest.raises(TrackError, match="at least 3 points"):
        Path.from_arrays([0, 1], [0, 0], [0, 0], closed=True)
    with pytest.raises(TrackError, match=r"point 2: x, y must be finite"):
        Path.from_points([0, np.nan, 2, 3], [0, 1, 2, 3], closed=False, step=1.0)
    with pytest.raises(TrackError, match="step must be > 0 m, got -1"):
        Path.from_points([0, 1, 2, 3], [0, 1, 2, 3], closed=False, step=-1)
