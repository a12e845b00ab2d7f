"""lapsim's NumPy cubic spline against SciPy's ``CubicSpline``: same fit, same values.

Measured at the commit that added it (SciPy 1.17.1): bit for bit on every case below and on
the reference lines of every bundled track; the tolerance, 1e-12 of the values' scale, leaves
room for a LAPACK built with fused multiply-adds.
"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline as ScipySpline

from lapsim.errors import TrackError
from lapsim.io.track_catalog import load_track
from lapsim.track.cubic import CubicSpline, solve_tridiagonal

REL = 1e-12


def _knots(rng, n, spread):
    """Increasing knots from 0; ``spread`` > 1 makes neighbouring spacings differ widely."""
    return np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.0, n - 1) ** spread)])


def assert_same_spline(t, y, bc_type):
    ours, ref = CubicSpline(t, y, bc_type), ScipySpline(t, y, axis=0, bc_type=bc_type)
    np.testing.assert_array_equal(ours.x, ref.x)
    np.testing.assert_allclose(ours.c, ref.c, rtol=0, atol=REL * np.abs(ref.c).max())
    rng = np.random.default_rng(len(t))
    span = t[-1] - t[0]
    at = np.concatenate(
        [
            t,
            rng.uniform(t[0] - 0.3 * span, t[-1] + 0.3 * span, 500),
            [t[0], t[-1], np.nextafter(t[-1], 0.0)],
        ]
    )
    for nu in range(5):
        got, want = ours(at, nu), ref(at, nu)
        scale = max(np.abs(want).max(), 1e-300)
        np.testing.assert_allclose(got, want, rtol=0, atol=REL * scale, err_msg=f"nu={nu}")


@pytest.mark.parametrize("n", [4, 5, 6, 9, 40, 301])
@pytest.mark.parametrize("spread", [1.0, 6.0])
def test_not_a_knot_matches_scipy(n, spread):
    rng = np.random.default_rng(n)
    assert_same_spline(_knots(rng, n, spread), rng.normal(size=(n, 2)) * 100.0, "not-a-knot")


@pytest.mark.parametrize("n", [4, 5, 6, 9, 40, 301])
@pytest.mark.parametrize("spread", [1.0, 6.0])
def test_periodic_matches_scipy(n, spread):
    rng = np.random.default_rng(n + 1000)
    y = rng.normal(size=(n, 2)) * 100.0
    y[-1] = y[0]
    assert_same_spline(_knots(rng, n, spread), y, "periodic")


def test_spacings_that_make_lapack_swap_rows():
    # a spacing far above the sum of the two before it: partial pivoting swaps rows there
    t = np.array([0.0, 1.0, 2.0, 100.0, 101.0, 102.0, 103.0, 400.0, 401.0, 402.5])
    y = np.random.default_rng(1).normal(size=(10, 2))
    assert_same_spline(t, y, "not-a-knot")
    y[-1] = y[0]
    assert_same_spline(t, y, "periodic")


@pytest.mark.parametrize("n", [2, 3])
def test_two_and_three_points(n):
    rng = np.random.default_rng(n)
    assert_same_spline(_knots(rng, n, 1.0), rng.normal(size=(n, 2)), "not-a-knot")


@pytest.mark.parametrize("name", ["Monza", "berlin_2018", "fsg"])
def test_bundled_reference_lines_match_scipy(name):
    track = load_track(name)
    pts = track.centerline.points
    closed = np.vstack([pts, pts[:1]])
    t = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    assert_same_spline(t, closed, "periodic")
    assert_same_spline(t[:-1], pts, "not-a-knot")


def test_evaluation_keeps_the_shape_of_t():
    t = np.arange(6.0)
    y = np.column_stack([np.sin(t), np.cos(t)])
    spline = CubicSpline(t, y)
    assert spline(2.5).shape == (2,)
    assert spline(np.zeros((3, 4)), 1).shape == (3, 4, 2)
    np.testing.assert_allclose(spline(2.5), ScipySpline(t, y)(2.5), rtol=REL)


def test_periodic_evaluation_wraps():
    t = np.linspace(0.0, 10.0, 11)
    y = np.column_stack([np.cos(t * 2 * np.pi / 10), np.sin(t * 2 * np.pi / 10)])
    y[-1] = y[0]
    spline = CubicSpline(t, y, "periodic")
    np.testing.assert_allclose(spline(13.0), spline(3.0), rtol=1e-14)
    np.testing.assert_allclose(spline(-2.0, 2), spline(8.0, 2), rtol=1e-14)


def test_bad_input_is_refused():
    t = np.arange(5.0)
    with pytest.raises(ValueError, match="bc_type"):
        CubicSpline(t, np.zeros((5, 2)), "natural")
    with pytest.raises(ValueError, match="increasing"):
        CubicSpline(t[::-1], np.zeros((5, 2)))
    with pytest.raises(ValueError, match="periodic"):
        CubicSpline(t, np.arange(10.0).reshape(5, 2), "periodic")


def test_solve_tridiagonal_with_and_without_row_swaps():
    rng = np.random.default_rng(5)
    for n in (2, 3, 7, 50):
        lower, upper = rng.normal(size=n - 1), rng.normal(size=n - 1)
        diag = rng.normal(size=n) * (10.0 if n == 50 else 0.1)  # dominant, and not
        b = rng.normal(size=(n, 3))
        a = np.diag(diag) + np.diag(lower, -1) + np.diag(upper, 1)
        np.testing.assert_allclose(a @ solve_tridiagonal(lower, diag, upper, b), b, atol=1e-9)


def test_singular_system_is_an_error():
    with pytest.raises(TrackError, match="singular"):
        solve_tridiagonal(np.zeros(2), np.zeros(3), np.zeros(2), np.ones((3, 1)))
