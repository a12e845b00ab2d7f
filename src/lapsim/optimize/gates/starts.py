"""The design gates and the start lines of the ``gates`` descents."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from lapsim.errors import LapsimError
from lapsim.optimize.common import offset_to_lambda

if TYPE_CHECKING:
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

_log = logging.getLogger(__name__)


def design_gates(track: Track, gate_step: float) -> np.ndarray:
    """Station indices of about one design gate per ``gate_step`` [m] (open: both ends).

    >>> from lapsim.io.track_catalog import load_track
    >>> track = load_track("fsg")          # 309 m, a station every 0.5 m
    >>> len(track), len(design_gates(track, 2.0))
    (617, 154)
    """
    n = len(track)
    if track.closed:
        m = min(n, max(8, int(round(track.length / gate_step))))
        return np.unique(np.round(np.linspace(0, n, m, endpoint=False)).astype(np.int64))
    m = min(n, max(4, int(round(track.length / gate_step)) + 1))
    return np.unique(np.round(np.linspace(0, n - 1, m)).astype(np.int64))


def _smoothed(values: np.ndarray, half: int, closed: bool) -> np.ndarray:
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    if closed:
        ext = np.concatenate([values[-half:], values, values[:half]]) if half else values
        return np.convolve(ext, kernel, mode="valid")
    return np.convolve(np.pad(values, half, mode="edge"), kernel, mode="valid")


def start_lines(track: Track, vehicle: Vehicle, names, lo, hi, margin) -> dict[str, np.ndarray]:
    """Lambda at every gate for each named start line (``docs/methods/gates.md``). [-]"""
    centre = np.clip(offset_to_lambda(track, np.zeros(len(track))), lo, hi)
    width = float(np.mean(track.width))
    spacing = track.length / len(track)
    kappa = _smoothed(track.curvature, max(1, int(round(3.0 * width / spacing))), track.closed)
    bias = np.clip(kappa * 5.0 * width, -1.0, 1.0)  # +1: a left turn of radius <= 5 widths
    toward_left = np.where(bias > 0, bias * (lo - centre), -bias * (hi - centre))
    out = {}
    for name in names:
        if name == "centre":
            out[name] = centre
        elif name == "inside":
            out[name] = centre + toward_left
        elif name == "outside":
            out[name] = centre + np.where(bias > 0, bias * (hi - centre), -bias * (lo - centre))
        elif name == "mincurv":
            try:
                from lapsim.optimize.mincurv import mincurv
            except ImportError as exc:  # the QP methods are optional for this one
                _log.warning("gates: no mincurv start (%s)", exc)
                continue
            try:
                out[name] = np.clip(mincurv(track, vehicle, margin=margin).lam, lo, hi)
            except (LapsimError, ValueError, RuntimeError) as exc:  # one start less, not a failure
                _log.warning("gates: no mincurv start (%s)", exc)
    return {k: np.clip(v, lo, hi) for k, v in out.items()}
