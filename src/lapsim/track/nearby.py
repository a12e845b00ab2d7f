"""Neighbour searches on plane points with a grid of square cells, in NumPy.

What the track checks need of a k-d tree, without importing ``scipy.spatial`` (which pulls in
much of SciPy) to load a track: every pair of points within a distance (:func:`pairs_within`)
and the nearest of a set of points (:func:`nearest_point`). Points are binned into square
cells at least as wide as the search radius, so every neighbour within the radius lies in
the 3 x 3 cells around a point's own cell.
"""

from __future__ import annotations

import numpy as np

#: Most cells of a grid per point searched: cells are made wider than the radius where the
#: extent needs more (the searches stay exact, wider cells only hold more candidates). [-]
_CELLS_PER_POINT = 16


def _grid_candidates(
    queries: np.ndarray, points: np.ndarray, size: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` of query ``i`` and point ``j`` in the same or a neighbouring cell of
    side ``size`` (or wider, see :data:`_CELLS_PER_POINT`): every pair closer than ``size``
    is among them (unordered)."""
    lo_corner = np.minimum(queries.min(axis=0), points.min(axis=0))
    extent = np.maximum(queries.max(axis=0), points.max(axis=0)) - lo_corner
    budget = _CELLS_PER_POINT * (len(queries) + len(points)) + 64
    size = max(size, float(np.sqrt(np.prod(extent + size) / budget)))
    # cells numbered from 1 in each direction: a ring of empty cells around the data
    cols, rows = (int(v) + 3 for v in np.floor(extent / size))
    cell_q = np.floor((queries - lo_corner) / size).astype(np.int64) + 1
    cell_p = np.floor((points - lo_corner) / size).astype(np.int64) + 1
    key_p = cell_p[:, 0] * rows + cell_p[:, 1]
    order = np.argsort(key_p, kind="stable")
    first = np.concatenate([[0], np.cumsum(np.bincount(key_p, minlength=cols * rows))])
    base = cell_q[:, 0] * rows + cell_q[:, 1]
    found_i, found_j = [], []
    for shift in (-rows - 1, -rows, -rows + 1, -1, 0, 1, rows - 1, rows, rows + 1):
        lo = first[base + shift]
        count = first[base + shift + 1] - lo
        total = int(count.sum())
        if total == 0:
            continue
        start = np.cumsum(count) - count  # where each query's run begins in the output
        found_i.append(np.repeat(np.arange(len(queries)), count))
        found_j.append(order[np.arange(total) - np.repeat(start - lo, count)])
    if not found_i:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(found_i), np.concatenate(found_j)


def pairs_within(a, b, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Every pair ``(i, j)`` with ``|a[i] - b[j]| <= radius``, ordered by ``i`` then ``j``.

    Parameters
    ----------
    a, b : array_like, shape (n, 2) and (m, 2)
        Points. [m]
    radius : float
        > 0. [m]

    Returns
    -------
    (i, j) : tuple of int ndarray

    >>> pairs_within([[0.0, 0.0], [5.0, 0.0]], [[0.5, 0.0], [4.0, 0.0], [9.0, 9.0]], 1.0)
    (array([0, 1]), array([0, 1]))
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) == 0 or len(b) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    i, j = _grid_candidates(a, b, float(radius))
    d = a[i] - b[j]
    keep = d[:, 0] ** 2 + d[:, 1] ** 2 <= radius**2
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return i[order], j[order]


def nearest_point(points, queries) -> np.ndarray:
    """Index of the point of ``points`` nearest to each query (the lowest of equally near ones).

    Searched on a grid of cells as wide as the longest gap between consecutive points, then,
    for queries whose nearest point lies farther than that, on grids four times as coarse.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Points (a polyline's vertices, say), n >= 1. [m]
    queries : array_like, shape (m, 2)
        [m]

    Returns
    -------
    ndarray of int, shape (m,)

    >>> nearest_point([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [[1.9, 0.4], [-3.0, 0.0]])
    array([2, 0])
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    queries = np.asarray(queries, dtype=float).reshape(-1, 2)
    result = np.zeros(len(queries), dtype=np.int64)
    if len(queries) == 0 or len(points) == 1:
        return result
    gaps = np.hypot(*np.diff(points, axis=0).T)
    size = max(float(gaps.max()) if len(gaps) else 0.0, 1e-9)
    extent = float(np.max(np.ptp(np.vstack([points, queries]), axis=0)))
    todo = np.arange(len(queries))
    big = np.iinfo(np.int64).max
    while len(todo):
        qi, pj = _grid_candidates(queries[todo], points, size)
        d = queries[todo][qi] - points[pj]
        d2 = d[:, 0] ** 2 + d[:, 1] ** 2
        best = np.full(len(todo), np.inf)
        np.minimum.at(best, qi, d2)
        nearest = np.full(len(todo), big)
        at_best = d2 == best[qi]
        np.minimum.at(nearest, qi[at_best], pj[at_best])  # the lowest of equally near ones
        # sure where nothing outside the 3 x 3 cells can be nearer (all of it, once the cells
        # are wider than the data)
        sure = (best <= size**2) | (size > extent)
        result[todo[sure]] = nearest[sure]
        todo = todo[~sure]
        size *= 4.0
    return result


__all__ = ["nearest_point", "pairs_within"]
