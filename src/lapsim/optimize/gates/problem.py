"""One start's problem: the lap time on the spline through the design gates, its projection on
the bounds at every station, the descent metric and the evaluation counters."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as splinalg

from lapsim.optimize.gates import crossings
from lapsim.optimize.gates.spline import build_spline, lap_time, lap_time_gradient, line_geometry
from lapsim.simulate.adjoint import simulate_geometry

if TYPE_CHECKING:
    from lapsim.optimize.gates.parallel import _StopFlag


MAX_MOVE = 1.0  # [m] the largest lateral move of any gate in a first trial step
#: A station outside its bounds pushes the design gates that carry at least this share of it.
STATION_PUSH_SHARE = 0.2


def _smoothing_metric(knots: np.ndarray, closed: bool, length: float):
    """Factorized ``M = I + length^4 D2' D2`` on the design gates, ``D2`` the second
    difference of the lateral offset over the knot spacing (a Sobolev metric: a wiggle of
    wavelength ``2 pi length`` costs about twice its plain size). [-]"""
    h = np.diff(knots)
    m = len(h) if closed else len(h) + 1
    rows = np.arange(m) if closed else np.arange(1, m - 1)
    hp = h[(rows - 1) % len(h)]
    hn = h[rows % len(h)] if closed else h[rows]
    mean = 0.5 * (hp + hn)
    cols = np.concatenate([(rows - 1) % m, rows, (rows + 1) % m])
    vals = np.concatenate([1.0 / (hp * mean), -(1.0 / hp + 1.0 / hn) / mean, 1.0 / (hn * mean)])
    d2 = sparse.csr_matrix((vals, (np.tile(np.arange(len(rows)), 3), cols)), shape=(len(rows), m))
    metric = sparse.identity(m, format="csc") + length**4 * (d2.T @ d2).tocsc()
    return splinalg.factorized(metric.tocsc())


class _Stopped(Exception):
    """The shared stop flag is set: Ctrl-C, a progress callback that raised
    KeyboardInterrupt, or an error in another start."""


class _Problem:
    """The lap time on the spline through the design gates, its bounds and counters.

    ``stop`` (a :class:`_StopFlag`) is checked before every lap simulation of the descent:
    once it is set, :meth:`value` and :meth:`value_grad` raise :class:`_Stopped`.
    """

    def __init__(
        self,
        track,
        vehicle,
        pv,
        gates,
        lam_start,
        lo_full,
        hi_full,
        smoothing,
        stop: _StopFlag | None = None,
    ):
        self.track, self.vehicle = track, vehicle
        self.stop = stop
        self.spline = build_spline(track, gates, lam_start)
        self.pv = pv
        self.lo, self.hi = lo_full[gates], hi_full[gates]
        self.lo_full, self.hi_full = lo_full, hi_full
        self.width = track.width[gates]
        self._solve = _smoothing_metric(self.spline.knots, track.closed, smoothing)
        self._stations: tuple[Any, ...] | None = None  # (c, A, valid, rows, cols, share)
        self._tau = None
        self.last_move = MAX_MOVE  # [m] largest gate move of the last accepted step
        self.evaluations = 0
        self.gradients = 0

    def refresh(self, lam) -> None:
        """Linearize the lambda of every station between the design gates at ``lam``."""
        if len(self.spline.gates) == len(self.track):
            return
        c, a, self._tau = crossings.station_map(self.track, self.spline, lam, self._tau)
        a = a.tocoo()
        strong = a.data >= STATION_PUSH_SHARE * np.maximum(a.data.max(initial=0.0), 1e-300)
        rows, cols, vals = a.row[strong], a.col[strong], a.data[strong]
        valid = np.zeros(len(c), dtype=bool)
        valid[a.row] = True
        share = np.bincount(rows, vals, minlength=len(c))
        self._stations = (c, a.tocsr(), valid, rows, cols, np.where(share > 0, share, 1.0))

    def project(self, lam) -> np.ndarray:
        """Clip to the bounds at the design gates, then push the two design gates around any
        station whose lambda (linearized) leaves its bounds inwards until none does. [-]"""
        lam = np.clip(lam, self.lo, self.hi)
        if self._stations is None:
            return lam
        c, a, valid, rows, cols, share = self._stations
        lo_st, hi_st = self.lo_full, self.hi_full
        for _ in range(12):
            mu = c + a @ lam
            under = np.where(valid, lo_st - mu, 0.0)
            over = np.where(valid, mu - hi_st, 0.0)
            if max(under.max(), over.max()) <= 1e-7:
                break
            up = np.zeros(len(lam))
            down = np.zeros(len(lam))
            np.maximum.at(up, cols, np.maximum(under[rows], 0.0) / share[rows])
            np.maximum.at(down, cols, np.maximum(over[rows], 0.0) / share[rows])
            lam = np.clip(lam + up - down, self.lo, self.hi)
        return lam

    def station_lambda(self, lam) -> np.ndarray:
        """Lambda at every station of the line through ``lam``, within the bounds. [-]"""
        full = crossings.station_lambda(self.track, self.spline, lam, self._tau)
        return np.clip(full, self.lo_full, self.hi_full)

    def line_lap_time(self, full) -> float:
        """Lap time on ``track.line(full)``, the line as it is returned. [s]"""
        from lapsim.simulate.lap import simulate_lap

        return float(simulate_lap(self.track.line(full), self.vehicle).lap_time)

    def precondition(self, g: np.ndarray, free: np.ndarray) -> np.ndarray:
        """``W^-1 M^-1 W^-1 g`` on the free gates (W = gate width: metres of offset). [-]"""
        out = self._solve(np.where(free, g, 0.0) / self.width) / self.width
        return np.where(free, out, 0.0)

    def _check_stop(self) -> None:
        if self.stop is not None and self.stop.is_set():
            raise _Stopped

    def value(self, lam):
        """Lap time on the sampled spline through ``lam``; inf if the car stalls. [s]"""
        self._check_stop()
        self.evaluations += 1
        return lap_time(self.spline, self.pv, lam)

    def value_grad(self, lam):
        """Lap time [s] and its gradient in the design lambdas [s]."""
        self._check_stop()
        self.gradients += 1
        t, g, _ = lap_time_gradient(self.spline, self.pv, lam)
        return t, g

    def decisions(self, lam):
        """The simulation on the sampled spline through ``lam`` with its discrete decisions
        (not interrupted by the stop flag): ``(time step per sample [s], gear, shift
        direction, distance along the line of every sample [m])``."""
        self.evaluations += 1
        geom = line_geometry(self.spline, lam)
        out = simulate_geometry(self.pv, geom)
        distance = np.concatenate([[0.0], np.cumsum(geom.segment_length)[:-1]])
        return out.trace["dt"], out.trace["gear"], out.trace["shift_dir"], distance
