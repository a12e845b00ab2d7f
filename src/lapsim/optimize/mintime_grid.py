"""The grid of ``mintime`` and moving lines between it and the track: the smoothed reference
line, the lateral bounds, the start on the grid, and the line back on the track's gates.

Used by :func:`lapsim.optimize.mintime.optimize_mintime`; the method: ``docs/methods/mintime.md``.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from lapsim.optimize.common import grid_step, lambda_limits, lateral_limits
from lapsim.track.geometry import fit_spline

if TYPE_CHECKING:
    from lapsim.track.track import Track

_log = logging.getLogger(__name__)

#: Gaussian smoothing of the grid's reference line, in stations (see :func:`smoothed_grid`). [-]
SMOOTHING = 1.0
#: Step of the dense curve on which lines are cut with the gates. [m]
CUT_STEP = 0.25
#: How far, in points of the line, from the point abreast of a gate its crossing is sought. [-]
CUT_WINDOW = 4
#: Share of the point-mass speeds the load-transfer model starts from. [-]
DOUBLE_TRACK_START = 0.95
#: Inset of the optimization's lateral bounds from the track's limit lines, so that the line
#: mapped back onto the track's gates needs no clipping there (see :func:`grid_limits`). [m]
LIMIT_BUFFER = 0.05
#: Half length of the bump that moves a line back inside a limit it crosses. [m]
EASE_LENGTH = 20.0


def smoothed_grid(track: Track, step: float) -> Track:
    """The track resampled at ``step`` with its reference line smoothed, widths kept.

    The optimal control model integrates the curvature of the reference line; where that is
    noisy from station to station (real circuits: the racetrack-database lines jitter by a few
    millimetres) the trapezoidal rule averages the noise away, and a line drawn as offsets
    from the noisy reference would carry the jitter the model never saw. So the grid's
    reference line is a Gaussian-smoothed copy (``SMOOTHING`` stations), with the widths
    measured again to the same boundaries; lines move between it and the track's gates as
    curves (:func:`cut_gates`), not as offsets. An open course keeps its two end points, so the
    grid starts and ends on the track's first and last gates.
    """
    from scipy.ndimage import gaussian_filter1d

    from lapsim.errors import TrackError
    from lapsim.track.path import Path
    from lapsim.track.track import Track as TrackType

    closed = bool(track.closed)
    base = track if abs(grid_step(track) - step) < 1e-6 * step else track.resampled(step)
    mode = "wrap" if closed else "nearest"
    x = gaussian_filter1d(base.x, SMOOTHING, mode=mode)
    y = gaussian_filter1d(base.y, SMOOTHING, mode=mode)
    if not closed:
        x[[0, -1]], y[[0, -1]] = base.x[[0, -1]], base.y[[0, -1]]
    points = np.column_stack([x, y])
    try:
        normal = Path.from_samples(x, y, closed).normal
        width_left = np.einsum("ij,ij->i", base.left_boundary - points, normal)
        width_right = np.einsum("ij,ij->i", points - base.right_boundary, normal)
        return TrackType(
            name=base.name,
            closed=closed,
            step=base.step,
            x=x,
            y=y,
            width_left=width_left,
            width_right=width_right,
            source=base.source,
            kind=base.kind,
        )
    except TrackError:  # pragma: no cover - smoothing a valid track keeps it valid
        _log.info(
            "%s: the smoothed reference line is not a valid track; using it unsmoothed", track.name
        )
        return base


def cut_gates(track: Track, points: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Where the curve through ``points`` crosses each gate of ``track``, as the distance
    from the gate's left end. [m]

    The curve is the cubic spline through the points that the lap simulation fits through a
    line's points (periodic on a closed track, not-a-knot ends on an open one). Each gate is
    cut only within ``CUT_WINDOW`` points of ``near`` (the index, fractional, of the point
    abreast of that gate), so a course that crosses itself (a skidpad's figure eight) is cut
    on the right pass. The crossing is found on a dense polyline of that stretch, then made
    exact on the spline by Newton steps, so a line moved onto other gates keeps its shape.
    """
    closed = bool(track.closed)
    spline = fit_spline(np.asarray(points, dtype=float), closed)
    knots, end = spline.x, spline.x[-1]
    count = len(points)
    left = track.left_boundary
    span = track.right_boundary - left
    width = np.hypot(span[:, 0], span[:, 1])
    direction = span / width[:, None]
    # a window of parameters around the expected one: CUT_WINDOW knots each way, sampled densely
    knot_index = np.arange(knots.size, dtype=float)
    spacing = float(np.max(np.diff(knots)))
    offsets = np.linspace(
        -CUT_WINDOW * spacing,
        CUT_WINDOW * spacing,
        2 * int(np.ceil(CUT_WINDOW * spacing / CUT_STEP)) + 1,
    )
    centre = np.interp(np.asarray(near, dtype=float) % count if closed else near, knot_index, knots)
    t = centre[:, None] + offsets[None, :]
    t = t % end if closed else np.clip(t, 0.0, end)
    dense = spline(t)  # (gates, samples, 2)
    # signed distance of each sample from the gate's line; a crossing is a change of sign
    rel = dense - left[:, None, :]
    side = rel[..., 0] * direction[:, None, 1] - rel[..., 1] * direction[:, None, 0]
    along = rel[..., 0] * direction[:, None, 0] + rel[..., 1] * direction[:, None, 1]
    change = side[:, :-1] * side[:, 1:] <= 0.0
    denom = side[:, :-1] - side[:, 1:]
    divisible = change & (denom != 0.0)
    frac = np.clip(
        np.where(divisible, side[:, :-1] / np.where(divisible, denom, 1.0), 0.0), 0.0, 1.0
    )
    hit = along[:, :-1] + frac * (along[:, 1:] - along[:, :-1])
    inside = change & (hit >= -0.5 * width[:, None]) & (hit <= 1.5 * width[:, None])
    mid = offsets.size // 2
    score = np.where(inside, np.abs(np.arange(offsets.size - 1) + 0.5 - mid), np.inf)
    best = np.argmin(score, axis=1)
    found = np.isfinite(score[np.arange(best.size), best])
    rows = np.arange(best.size)
    t_hit = t[rows, best] + frac[rows, best] * (t[rows, best + 1] - t[rows, best])
    distance = hit[rows, best]
    if not found.all():  # a gate the curve misses: only just beyond the ends of an open line
        good = np.flatnonzero(found)
        bad = np.flatnonzero(~found)
        period = len(track) if closed else None
        distance[bad] = np.interp(bad, good, distance[good], period=period)
        t_hit[bad] = np.interp(bad, good, t_hit[good], period=period)

    def on_curve(t):  # the parameter wraps on a closed curve and stays on an open one
        return t % end if closed else np.clip(t, 0.0, end)

    def cross(a, b):
        return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

    t = t_hit
    for _ in range(3):
        offset = spline(on_curve(t)) - left
        slope = cross(spline(on_curve(t), 1), direction)
        t = t - cross(offset, direction) / np.where(np.abs(slope) > 1e-12, slope, 1e-12)
    exact = np.einsum("ij,ij->i", spline(on_curve(t)) - left, direction)
    # keep the polyline result where Newton wandered off (never seen on real lines)
    distance = np.where(np.abs(exact - distance) < 2.0 * CUT_STEP, exact, distance)
    return np.clip(distance, 0.0, width)


def abreast(gates: Track, points_of: Track) -> np.ndarray:
    """For each station of ``gates``, the (fractional) index of the station of ``points_of``
    at the same share of the course length: the point of a line on ``points_of`` that lies
    abreast of the gate, near enough for :func:`cut_gates`'s window. [-]"""
    share = gates.distance / gates.length
    return np.interp(
        share * points_of.length, points_of.distance, np.arange(len(points_of), dtype=float)
    )


def guess_on_grid(track, grid, lam, lap, n_min, n_max):
    """A line (``lam``, lambda per track gate) and its simulated ``lap``, on the grid's
    stations: a :class:`~lapsim.optimize.ocp_models.Guess`."""
    from lapsim.optimize.ocp_models import Guess

    cut = cut_gates(grid, track.gate_point(lam), abreast(grid, track))
    offset = np.clip(grid.width_left - cut, n_min, n_max)
    s = grid.distance
    if grid.closed:
        ds = np.roll(s, -1) - np.roll(s, 1)
        ds[0] += grid.length
        ds[-1] += grid.length
        slope = (np.roll(offset, -1) - np.roll(offset, 1)) / ds
    else:
        slope = np.gradient(offset, s)
    heading = np.arctan2(slope, 1.0 - offset * grid.curvature)
    along = along_line(grid, offset, lap.length)
    period = lap.length if grid.closed else None

    def at(values):
        return np.interp(along, lap.distance, values, period=period)

    return Guess(
        offset=offset,
        heading=heading,
        speed=at(lap.speed),
        accel_long=at(lap.accel_long),
        accel_lat=at(lap.accel_lat),
        curvature=at(lap.curvature),
    )


def along_line(grid: Track, offset, length: float) -> np.ndarray:
    """Where the point at ``offset`` from each grid station lies along the line through them,
    as a distance from the first: the chord lengths between the points, scaled to the line's
    ``length`` (its simulated path's). [m]"""
    points = np.column_stack([grid.x, grid.y]) + np.asarray(offset)[:, None] * grid.normal
    if grid.closed:
        chords = np.hypot(*np.diff(np.vstack([points, points[:1]]), axis=0).T)
        along = np.concatenate([[0.0], np.cumsum(chords)[:-1]])
    else:
        chords = np.hypot(*np.diff(points, axis=0).T)
        along = np.concatenate([[0.0], np.cumsum(chords)])
    return along * (length / chords.sum())


def guess_from_point_mass(point_mass, grid, values):
    """A :class:`~lapsim.optimize.ocp_models.Guess` from the point-mass solution.

    The speeds are scaled by ``DOUBLE_TRACK_START``: the point mass corners a few per cent
    faster than the double track can (its tyres share one ellipse, no yaw balance), and IPOPT
    gets on faster from a start inside the limits than from one beyond them (on the
    handling_track 81 iterations instead of 147, for the same lap time to 0.03 %).
    """
    from lapsim.optimize.ocp_models import Guess
    from lapsim.vehicle.loads import resistance

    v = values["v"]
    factor = DOUBLE_TRACK_START
    fx = values["fx"]
    return Guess(
        offset=values["n"],
        heading=values["xi"],
        speed=factor * v,
        accel_long=factor**2 * (fx - resistance(point_mass.params, v)) / point_mass.mass,
        accel_lat=factor**2 * values["ay"],
        curvature=values["ay"] / (v * v),
    )


def grid_limits(track: Track, grid: Track, vehicle, margin) -> tuple[np.ndarray, np.ndarray]:
    """Offsets on the grid's stations between which the car stays within the track's own
    lambda limits, less :data:`LIMIT_BUFFER`. [m]

    The track's limit lines (its gates at the lambda limits) are cut with the grid's gates:
    the grid's reference line is smoothed, so its gates point a little differently, and the
    same clearance measured along them would let the line cross the track's limits by a few
    centimetres, which the final clip to the limits then bends into curvature spikes that the
    lap simulation must brake for.
    """
    lateral_limits(grid, vehicle, margin)  # the car fits the grid (a clear error if not)
    lam_lo, lam_hi = lambda_limits(track, vehicle, margin)
    near = abreast(grid, track)
    to_left = cut_gates(grid, track.gate_point(lam_lo), near)
    to_right = cut_gates(grid, track.gate_point(lam_hi), near)
    n_max = grid.width_left - to_left - LIMIT_BUFFER
    n_min = grid.width_left - to_right + LIMIT_BUFFER
    middle = 0.5 * (n_min + n_max)
    return np.minimum(n_min, middle), np.maximum(n_max, middle)


def to_track_lambda(track, grid, vehicle, margin, offset):
    """Lambda per track gate of the line with ``offset`` at the grid stations.

    Where the line still crosses a limit (by a few centimetres, where the track's width has a
    notch narrower than the grid's station spacing), it is moved back by a smooth bump
    (:func:`ease_into_limits`), not clipped: a clip is a kink, whose curvature spike the lap
    simulation must brake for.
    """
    points = np.column_stack([grid.x, grid.y]) + np.asarray(offset)[:, None] * grid.normal
    lam = cut_gates(track, points, abreast(track, grid)) / track.width
    lam_left, lam_right = lambda_limits(track, vehicle, margin)
    return ease_into_limits(track, lam, lam_left, lam_right)


def ease_into_limits(track, lam, lo, hi) -> np.ndarray:
    """``lam`` moved inside ``[lo, hi]`` by raised-cosine bumps :data:`EASE_LENGTH` long each
    side of every gate that crosses a limit, as large there as the crossing. [-]"""
    over_lo = np.maximum(lo - lam, 0.0)
    over_hi = np.maximum(lam - hi, 0.0)
    if not (over_lo.any() or over_hi.any()):
        return lam
    n = len(lam)
    half = max(int(np.ceil(EASE_LENGTH / grid_step(track))), 1)
    reach = np.arange(-half, half + 1)
    bump = 0.5 * (1.0 + np.cos(np.pi * reach / (half + 1)))
    out = lam.copy()
    for over, sign in ((over_lo, 1.0), (over_hi, -1.0)):
        push = np.zeros(n)
        for i in np.flatnonzero(over):
            idx = i + reach
            if track.closed:
                idx %= n
            else:
                keep = (idx >= 0) & (idx < n)
                idx, w = idx[keep], bump[keep]
                push[idx] = np.maximum(push[idx], over[i] * w)
                continue
            push[idx] = np.maximum(push[idx], over[i] * bump)
        out += sign * push
    return np.clip(out, lo, hi)
