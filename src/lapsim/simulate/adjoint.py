"""Adjoint (reverse sweep) of the lap simulation: the lap time's sensitivity to the curvature
and the segment length at every point of a sampled line, with the kernel's discrete decisions
(gear, shift, which limit binds) held fixed. The method and its equations:
``docs/methods/gates.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lapsim._jit import njit
from lapsim.simulate import kernel
from lapsim.simulate.braking import braking_reach
from lapsim.simulate.driving import STATUS_STALLED, drive_step
from lapsim.simulate.limits import cornering_margin
from lapsim.vehicle.powertrain import engine_torque

#: Relative step of the finite differences of the kernel's step functions. [-]
_FD_REL = 1e-7


class SampledLine(Protocol):
    """What the simulation reads of a sampled line (e.g. a gates ``LineGeometry``)."""

    @property
    def curvature(self) -> np.ndarray: ...  # [1/m], one per sample

    @property
    def segment_length(self) -> np.ndarray: ...  # [m], one per sample (open: the last is 0)

    @property
    def closed(self) -> bool: ...


@njit(cache=True, nogil=True)
def _drive_step(p, t, x, gear, shift_left, out):
    """One forward step of the kernel after its gear decision, as a vector function.

    ``x = [speed, delivered torque, previous dt, curvature, segment length, backward-profile
    speed at the next point]``; ``out = [dt, next speed, next delivered torque, next previous
    dt]``. A thin wrapper of :func:`lapsim.simulate.driving.drive_step`, the very step the lap
    simulation runs, so that the replay is the simulation.
    """
    step = drive_step(p, t, x[0], x[1], x[2], x[3], x[4], x[5], gear, shift_left, 1.0, 0.0)
    out[0] = step.dt
    out[1] = step.speed
    out[2] = step.torque
    out[3] = step.dt if step.dt > 0.0 else x[2]


@njit(cache=True, nogil=True)
def _drive_jacobians(p, t, curvature, seg, lap, slope, closed, start, t0, dp0, jac):
    """Jacobian of every forward step at the kernel's own states (the recorded speeds, gears,
    shifts and time steps of ``lap``, a KernelLap; the delivered torque replayed from ``t0``),
    by forward differences; returns the largest difference between the replayed and the
    recorded next speeds. [m s^-1]

    Where the speed at a point is its cornering bound (``speed == bound``: capped there by a
    backward profile that is the bound), the friction ellipse is at its singular edge and the
    partial derivatives in speed and in curvature are both huge and cancel. There the speed is
    a function of that point's own curvature, ``v = bound(kappa)``, so the curvature column is
    the directional difference along ``(d bound / d kappa, 1)`` and the speed column is zero.
    """
    bound, back = lap.bound, lap.back
    speed, gear, dt = lap.trace.speed, lap.trace.gear, lap.trace.dt
    shift_dir, shift_elapsed = lap.trace.shift_dir, lap.trace.shift_elapsed
    n = curvature.shape[0]
    steps = n if closed else n - 1
    floor = np.array([1.0, 1.0, 1e-3, 1e-4, 1e-3, 1.0])
    x = np.empty(6)
    xp = np.empty(6)
    base = np.empty(4)
    pert = np.empty(4)
    t_del = t0
    dp = dp0
    err = 0.0
    i = start
    for s in range(steps):
        j = i + 1 if i + 1 < n else 0
        g = gear[i]
        shift_left = p.shift_time - shift_elapsed[i] if shift_dir[i] != 0 else 0.0
        x[0] = speed[i]
        x[1] = t_del
        x[2] = dp
        x[3] = curvature[i]
        x[4] = seg[i]
        x[5] = back[j]
        _drive_step(p, t, x, g, shift_left, base)
        on_bound = speed[i] == bound[i]
        for c in range(6):
            for q in range(6):
                xp[q] = x[q]
            h = _FD_REL * max(abs(x[c]), floor[c])
            xp[c] = x[c] + h
            h = xp[c] - x[c]
            if on_bound and c == 0:
                for r in range(4):
                    jac[s, r, c] = 0.0
                continue
            if on_bound and c == 3:
                xp[0] = x[0] + slope[i] * h
            _drive_step(p, t, xp, g, shift_left, pert)
            for r in range(4):
                jac[s, r, c] = (pert[r] - base[r]) / h
        err = max(err, abs(base[1] - speed[j]))
        t_del = base[2]
        dp = dt[i] if dt[i] > 0.0 else dp
        i = j
    return err


@njit(cache=True, nogil=True)
def _drive_reverse(jac, start, n, steps, seed, weight, g_kappa, g_seg, g_back):
    """Reverse sweep of the forward pass; returns the adjoint of the start state."""
    lv, lt, lp = seed[0], seed[1], seed[2]
    for s in range(steps - 1, -1, -1):
        i = (start + s) % n
        j = i + 1 if i + 1 < n else 0
        a = (weight, lv, lt, lp)
        adj = np.zeros(6)
        for c in range(6):
            adj[c] = (
                a[0] * jac[s, 0, c]
                + a[1] * jac[s, 1, c]
                + a[2] * jac[s, 2, c]
                + a[3] * jac[s, 3, c]
            )
        lv, lt, lp = adj[0], adj[1], adj[2]
        g_kappa[i] += adj[3]
        g_seg[i] += adj[4]
        g_back[j] += adj[5]
    out = np.empty(3)
    out[0], out[1], out[2] = lv, lt, lp
    return out


@njit(cache=True, nogil=True)
def _brake_reverse(p, t, curvature, seg, bound, back, closed, g_back, g_kappa, g_seg):
    """Reverse sweep of the backward pass; ``g_back`` is consumed, returns ``dT/d bound``."""
    n = bound.shape[0]
    start = int(np.argmin(bound)) if closed else n - 1
    g_bound = np.zeros(n)
    for s in range(n - 2, -1, -1):
        i = start - 1 - s
        if i < 0:
            i += n
        j = i + 1 if i + 1 < n else 0
        gb = g_back[i]
        if gb == 0.0:
            continue
        if back[i] < bound[i]:
            v, k, ds = back[j], curvature[i], seg[i]
            base = braking_reach(p, t, v, k, ds)
            hv = _FD_REL * max(v, 1.0)
            hk = _FD_REL * max(abs(k), 1e-4)
            hs = _FD_REL * max(ds, 1e-3)
            g_back[j] += gb * (braking_reach(p, t, v + hv, k, ds) - base) / hv
            g_kappa[i] += gb * (braking_reach(p, t, v, k + hk, ds) - base) / hk
            g_seg[i] += gb * (braking_reach(p, t, v, k, ds + hs) - base) / hs
        else:
            g_bound[i] += gb
    g_bound[start] += g_back[start]
    return g_bound


@njit(cache=True, nogil=True)
def bound_slope(p, t, curvature, bound):
    """``d bound / d kappa`` at every point (0 where the top speed caps it). [m^2 s^-1]"""
    n = curvature.shape[0]
    out = np.zeros(n)
    cap = p.speed_cap
    for i in range(n):
        ka = abs(curvature[i])
        if ka < 1e-12 or bound[i] >= cap * (1.0 - 1e-12):
            continue
        u = bound[i] * bound[i]
        hu = 1e-6 * u
        hk = 1e-6 * ka
        m_u = (cornering_margin(p, t, u + hu, ka) - cornering_margin(p, t, u - hu, ka)) / (2 * hu)
        m_k = (cornering_margin(p, t, u, ka + hk) - cornering_margin(p, t, u, ka - hk)) / (2 * hk)
        if m_u == 0.0:
            continue
        du = -m_k / m_u
        out[i] = (1.0 if curvature[i] > 0 else -1.0) * du / (2.0 * bound[i])
    return out


@dataclass(frozen=True, slots=True)
class GradientInfo:
    """By-products of one gradient: ``status`` of the kernel (0 = ok), ``replay_error``, the
    largest difference between the replayed and the kernel's speeds [m s^-1], and the
    sensitivities ``g_kappa`` [s m] and ``g_seg`` [s m^-1] per sample."""

    status: int
    replay_error: float
    g_kappa: np.ndarray
    g_seg: np.ndarray


def simulate_geometry(pv, geom: SampledLine):
    """Run :func:`lapsim.simulate.kernel.simulate` on a sampled line (its KernelLap)."""
    return kernel.simulate(pv, geom.curvature, geom.segment_length, geom.closed, kernel.NO_SCHEDULE)


def sampled_lap_time(pv, geom: SampledLine) -> float:
    """Lap time of a sampled line; inf if the car stalls. [s]"""
    out = simulate_geometry(pv, geom)
    return float(out.trace.dt.sum()) if out.status != STATUS_STALLED else math.inf


def lap_time_sensitivities(pv, geom: SampledLine) -> tuple[float, GradientInfo]:
    """Lap time of a sampled line and its sensitivities to the curvature and the segment length
    of every sample (``GradientInfo.g_kappa`` [s m], ``g_seg`` [s m^-1]).

    Parameters
    ----------
    pv : lapsim.vehicle.params.PackedVehicle
        The packed car (:func:`lapsim.simulate.lap.packed`).
    geom : SampledLine
        The sampled line.

    Returns
    -------
    lap_time : float
        [s]; inf if the car stalls (the sensitivities are then zero).
    info : GradientInfo
    """
    kappa, seg, closed = geom.curvature, geom.segment_length, geom.closed
    out = simulate_geometry(pv, geom)
    bound, back, status = out.bound, out.back, out.status
    trace = out.trace
    gear, shift_dir, torque, dt = trace.gear, trace.shift_dir, trace.torque, trace.dt
    p, t = pv
    n = len(kappa)
    g_kappa, g_seg, g_back = np.zeros(n), np.zeros(n), np.zeros(n)
    if status == STATUS_STALLED:
        return math.inf, GradientInfo(int(status), 0.0, g_kappa, g_seg)
    steps = n if closed else n - 1
    jac = np.zeros((steps, 4, 6))
    if closed:
        start = int(np.argmin(back))
        prev = start - 1 if start > 0 else n - 1
        dp0 = dt[prev]
        while shift_dir[prev] != 0 and prev != start:  # the torque is kept through a shift
            prev = prev - 1 if prev > 0 else n - 1
        t0 = torque[prev]
    else:
        start = 0
        g0 = gear[0]
        w0 = p.launch if g0 == 0 else 0.0
        t0, dp0 = engine_torque(w0, t.curve_speed, t.curve_torque), 0.1
    slope = bound_slope(p, t, kappa, bound)
    replay_error = _drive_jacobians(p, t, kappa, seg, out, slope, closed, start, t0, dp0, jac)
    seed = np.zeros(3)
    seed = _drive_reverse(jac, start, n, steps, seed, 1.0, g_kappa, g_seg, g_back)
    if closed:  # periodic start state: its adjoint seeds the end state again
        for _ in range(4):
            if not np.any(seed):
                break
            seed = _drive_reverse(jac, start, n, steps, seed, 0.0, g_kappa, g_seg, g_back)
    g_bound = _brake_reverse(p, t, kappa, seg, bound, back, closed, g_back, g_kappa, g_seg)
    g_kappa += g_bound * slope
    info = GradientInfo(int(status), replay_error, g_kappa, g_seg)
    return float(dt.sum()), info
