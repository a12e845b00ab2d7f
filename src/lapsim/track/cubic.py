"""Interpolating cubic splines in NumPy, with the fit and evaluation of SciPy's ``CubicSpline``.

Loading a track fits a spline or two; importing ``scipy.interpolate`` for them would cost far
more than the fit (it pulls in much of SciPy). :class:`CubicSpline` does the same arithmetic as
``scipy.interpolate.CubicSpline(x, y, axis=0, bc_type=...)`` for the two boundary conditions
lapsim uses, ``"periodic"`` and ``"not-a-knot"``: the same tridiagonal system for the first
derivatives at the knots, solved as LAPACK's ``dgtsv`` solves it (Gaussian elimination with
partial pivoting; the periodic system reduced to two tridiagonal solves and a scalar as SciPy
does), the same Hermite coefficients, and the same evaluation (interval search and term order).
The result matches SciPy to rounding, in practice bit for bit (``tests/unit/track``).
"""

from __future__ import annotations

import numpy as np

from lapsim.errors import TrackError

BOUNDARY_CONDITIONS = ("periodic", "not-a-knot")


class CubicSpline:
    """A C2 piecewise cubic ``t -> y`` through the points ``(x[i], y[i])``.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Strictly increasing knots.
    y : ndarray, shape (n, k)
        Values at the knots; ``"periodic"`` needs ``y[-1] == y[0]``.
    bc_type : str
        ``"periodic"`` (value, first and second derivative match at the ends; evaluation
        wraps ``t`` into ``[x[0], x[-1]]``) or ``"not-a-knot"`` (the third derivative is
        continuous at the second and last-but-one knot; evaluation extrapolates the end
        pieces).

    Attributes
    ----------
    x : ndarray, shape (n,)
        The knots.
    c : ndarray, shape (4, n - 1, k)
        Coefficients of each piece in powers of ``t - x[i]``, highest first (SciPy's layout).
    periodic : bool
    """

    __slots__ = ("_columns", "c", "periodic", "x")

    def __init__(self, x: np.ndarray, y: np.ndarray, bc_type: str = "not-a-knot") -> None:
        if bc_type not in BOUNDARY_CONDITIONS:
            raise ValueError(f"bc_type must be one of {BOUNDARY_CONDITIONS}, got {bc_type!r}")
        x = np.ascontiguousarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or len(x) < 2 or y.ndim != 2 or y.shape[0] != len(x):
            raise ValueError(f"x must be (n,) and y (n, k), n >= 2; got {x.shape}, {y.shape}")
        dx = np.diff(x)
        if not np.all(dx > 0):
            raise ValueError("x must be strictly increasing")
        periodic = bc_type == "periodic"
        if periodic and not np.array_equal(y[0], y[-1]):
            raise ValueError("a periodic spline needs y[-1] == y[0]")
        slope = np.diff(y, axis=0) / dx[:, None]
        s = _knot_derivatives(x, dx, y, slope, periodic)
        dxr = dx[:, None]
        t = (s[:-1] + s[1:] - 2 * slope) / dxr
        self.c = np.ascontiguousarray(
            np.stack((t / dxr, (slope - s[:-1]) / dxr - t, s[:-1], y[:-1]))
        )
        self._columns = tuple(np.ascontiguousarray(row) for row in self.c)  # each (n - 1, k)
        self.x = x
        self.periodic = periodic

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        """Value (``nu = 0``) or ``nu``-th derivative at ``t``.

        Returns
        -------
        ndarray, shape ``t.shape + (k,)``
        """
        if nu < 0:
            raise ValueError(f"nu must be >= 0, got {nu}")
        t = np.asarray(t, dtype=float)
        shape = t.shape
        t = t.ravel()
        x = self.x
        if self.periodic:
            t = x[0] + (t - x[0]) % (x[-1] - x[0])
        k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, len(x) - 2)
        s = (t - x[k])[:, None]
        # the terms in SciPy's order: the sum over powers kp >= nu of
        # (c[3 - kp] * s**(kp - nu)) * prefactor, the power built by repeated multiplication
        # and the sum started from 0.0
        res = np.zeros((len(t), self.c.shape[2]))
        z: np.ndarray | None = None  # s**(kp - nu); None for 1
        for kp in range(nu, 4):
            prefactor = 1.0
            for j in range(kp, kp - nu, -1):
                prefactor *= j
            term = self._columns[3 - kp].take(k, axis=0)
            if z is not None:
                term *= z
            if prefactor != 1.0:
                term *= prefactor
            res += term
            if kp < 3:
                z = s if z is None else z * s
        return res.reshape(shape + (self.c.shape[2],))


def _knot_derivatives(
    x: np.ndarray, dx: np.ndarray, y: np.ndarray, slope: np.ndarray, periodic: bool
) -> np.ndarray:
    """First derivatives at the knots: SciPy's system for the boundary condition."""
    n = len(x)
    dxr = dx[:, None]
    if n == 2:  # one piece: a straight line either way
        return np.vstack([slope[0], slope[0]])
    if n == 3 and periodic:
        t = (slope / dxr).sum(0) / (1.0 / dxr).sum(0)
        return np.broadcast_to(t, y.shape).copy()
    if n == 3:  # not-a-knot on three points: one parabola, a dense 3 x 3 system
        a = np.array([[1.0, 1.0, 0.0], [dx[1], 2 * (dx[0] + dx[1]), dx[0]], [0.0, 1.0, 1.0]])
        b = np.vstack([2 * slope[0], 3 * (dxr[0] * slope[1] + dxr[1] * slope[0]), 2 * slope[1]])
        return np.linalg.solve(a, b)
    # banded rows: upper, diagonal, lower (a[0, i + 1], a[1, i], a[2, i - 1] of row i)
    a = np.zeros((3, n))
    a[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
    a[0, 2:] = dx[:-1]
    a[-1, :-2] = dx[1:]
    b = np.empty(y.shape)
    b[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    if periodic:
        # y[-1] == y[0]: n - 1 unknowns in a cyclic system; the last unknown is eliminated,
        # leaving two tridiagonal solves of n - 2 rows (SciPy's "condensed" system)
        a = a[:, :-1]
        a[1, 0] = 2 * (dx[-1] + dx[0])
        a[0, 1] = dx[-1]
        b = b[:-1]
        a_m1_0, a_m1_m2 = dx[-2], dx[-1]
        a_m1_m1 = 2 * (dx[-1] + dx[-2])
        a_m2_m1, a_0_m1 = dx[-3], dx[0]
        b[0] = 3 * (dxr[0] * slope[-1] + dxr[-1] * slope[0])
        b[-1] = 3 * (dxr[-1] * slope[-2] + dxr[-2] * slope[-1])
        ac = a[:, :-1]
        b1 = b[:-1]
        b2 = np.zeros(b1.shape)
        b2[0] = -a_0_m1
        b2[-1] = -a_m2_m1
        # b2's columns are equal, so one of them is solved and repeated
        s12 = solve_tridiagonal(ac[2, :-1], ac[1], ac[0, 1:], np.column_stack([b1, b2[:, :1]]))
        s1, s2 = s12[:, :-1], np.repeat(s12[:, -1:], b1.shape[1], axis=1)
        s_m1 = (b[-1] - a_m1_0 * s1[0] - a_m1_m2 * s1[-1]) / (
            a_m1_m1 + a_m1_0 * s2[0] + a_m1_m2 * s2[-1]
        )
        s = np.empty(y.shape)
        s[:-2] = s1 + s_m1 * s2
        s[-2] = s_m1
        s[-1] = s[0]
        return s
    # not-a-knot at both ends
    a[1, 0] = dx[1]
    a[0, 1] = x[2] - x[0]
    d = x[2] - x[0]
    b[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
    a[1, -1] = dx[-2]
    a[-1, -2] = x[-1] - x[-3]
    d = x[-1] - x[-3]
    b[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    return solve_tridiagonal(a[2, :-1], a[1], a[0, 1:], b)


def solve_tridiagonal(
    lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Solve a tridiagonal system the way LAPACK's ``dgtsv`` does.

    Gaussian elimination with partial pivoting (rows ``i`` and ``i + 1`` swap where the
    sub-diagonal entry is larger than the pivot, which fills in a second super-diagonal), then
    back substitution, in ``dgtsv``'s order of operations.

    Parameters
    ----------
    lower, diag, upper : ndarray, shapes (n - 1,), (n,), (n - 1,)
        Sub-diagonal, diagonal and super-diagonal.
    b : ndarray, shape (n, k)
        Right-hand sides.

    Returns
    -------
    ndarray, shape (n, k)

    >>> solve_tridiagonal(np.array([1.0]), np.array([2.0, 2.0]), np.array([1.0]),
    ...                   np.array([[3.0], [3.0]]))
    array([[1.],
           [1.]])
    """
    n = len(diag)
    if n == 1:
        return np.array(b, dtype=float) / diag[0]
    dl, d, du = lower.tolist(), diag.tolist(), upper.tolist()
    columns = [b[:, j].tolist() for j in range(b.shape[1])]
    plain = _eliminate_plain(dl, d, du)
    solved = (
        _solve_plain(*plain, du, columns)
        if plain is not None
        else _solve_pivoting(dl, d, du, columns)
    )
    return np.array(solved, dtype=float).T.reshape(b.shape)


def _eliminate_plain(
    dl: list[float], d: list[float], du: list[float]
) -> tuple[list[float], list[float]] | None:
    """The multipliers and the eliminated diagonal when no step swaps rows (the usual case,
    diagonally dominant systems); None when one would (or the system is singular)."""
    facts: list[float] = []
    diag = [d[0]]
    prev = d[0]
    for low, up, nxt in zip(dl, du, d[1:], strict=True):
        if not abs(prev) >= abs(low) or prev == 0.0:
            return None
        fact = low / prev
        prev = nxt - fact * up
        facts.append(fact)
        diag.append(prev)
    if prev == 0.0:
        return None
    return facts, diag


def _solve_plain(
    facts: list[float], diag: list[float], du: list[float], columns: list[list[float]]
) -> list[list[float]]:
    out = []
    n = len(diag)
    for col in columns:
        prev = col[0]
        fwd = [prev]
        for fact, value in zip(facts, col[1:], strict=True):
            prev = value - fact * prev
            fwd.append(prev)
        # back substitution, with dgtsv's (zero) second super-diagonal term kept
        x2 = fwd[n - 1] / diag[n - 1]
        x1 = (fwd[n - 2] - du[n - 2] * x2) / diag[n - 2]
        back = [x2, x1]
        for value, up, dg in zip(
            fwd[n - 3 :: -1] if n > 2 else [],
            du[n - 3 :: -1] if n > 2 else [],
            diag[n - 3 :: -1] if n > 2 else [],
            strict=True,
        ):
            x1, x2 = (value - up * x1 - 0.0 * x2) / dg, x1
            back.append(x1)
        out.append(back[::-1])
    return out


def _solve_pivoting(
    dl: list[float], d: list[float], du: list[float], columns: list[list[float]]
) -> list[list[float]]:
    """dgtsv's elimination with row interchanges (dl becomes the second super-diagonal)."""
    n = len(d)
    facts = [0.0] * (n - 1)
    swapped = [False] * (n - 1)
    for i in range(n - 1):
        if abs(d[i]) >= abs(dl[i]):
            if d[i] == 0.0:
                raise TrackError("the spline's system of equations is singular")
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            if i < n - 2:
                dl[i] = 0.0
        else:
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            if i < n - 2:
                dl[i] = du[i + 1]
                du[i + 1] = -fact * dl[i]
            du[i] = temp
            swapped[i] = True
        facts[i] = fact
    if d[n - 1] == 0.0:
        raise TrackError("the spline's system of equations is singular")
    for col in columns:
        for i in range(n - 1):
            if swapped[i]:
                temp = col[i]
                col[i] = col[i + 1]
                col[i + 1] = temp - facts[i] * col[i + 1]
            else:
                col[i + 1] = col[i + 1] - facts[i] * col[i]
        col[n - 1] = col[n - 1] / d[n - 1]
        col[n - 2] = (col[n - 2] - du[n - 2] * col[n - 1]) / d[n - 2]
        for i in range(n - 3, -1, -1):
            col[i] = (col[i] - du[i] * col[i + 1] - dl[i] * col[i + 2]) / d[i]
    return columns


__all__ = ["BOUNDARY_CONDITIONS", "CubicSpline", "solve_tridiagonal"]
