"""Adjoint (reverse sweep) of the lap simulation: the lap time's sensitivity to the curvature
and the segment length at every point of a sampled line, with the kernel's discrete decisions
(gear, shift, which limit binds) held fixed. The method and its equations:
``docs/methods/gates.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol

import numpy as np

from lapsim._jit import njit
from lapsim.simulate import kernel
from lapsim.simulate.braking import braking_reach
from lapsim.simulate.codes import Status
from lapsim.simulate.driving import drive_step
from lapsim.vehicle.envelope import bound_slope_at
from lapsim.vehicle.table import full_load_torque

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


class StepInput(IntEnum):
    """The inputs of one forward step, the columns of its Jacobian."""

    SPEED = 0  # speed at the start [m s^-1]
    TORQUE = 1  # delivered torque [N m]
    DT_PREV = 2  # previous step's time [s]
    CURVATURE = 3  # [1/m]
    SEGMENT = 4  # segment length [m]
    BACK_NEXT = 5  # braking profile at the next point [m s^-1]


class StepOutput(IntEnum):
    """The outputs of one forward step, the rows of its Jacobian."""

    DT = 0  # time of the step [s]
    SPEED = 1  # speed at its end [m s^-1]
    TORQUE = 2  # delivered torque after it [N m]
    DT_PREV = 3  # the next step's previous step time [s]


N_INPUTS = len(StepInput)
N_OUTPUTS = len(StepOutput)
#: The smallest step of the difference in each input (the relative step times the larger
#: of the value and this). [SI]
_FD_FLOOR = (1.0, 1.0, 1e-3, 1e-4, 1e-3, 1.0)


@njit(cache=True, nogil=True)
def _step_outputs(p, tab, x, gear, shift_left, out):
    """One forward step of the kernel after its gear decision: its inputs ``x`` (by
    :class:`StepInput`), its outputs written into ``out`` (by :class:`StepOutput`). A thin
    wrapper of :func:`lapsim.simulate.driving.drive_step`, the very step the lap simulation
    runs, so that the replay is the simulation."""
    dt_prev = x[StepInput.DT_PREV]
    step = drive_step(
        p,
        tab,
        x[StepInput.SPEED],
        x[StepInput.TORQUE],
        dt_prev,
        x[StepInput.CURVATURE],
        x[StepInput.SEGMENT],
        x[StepInput.BACK_NEXT],
        gear,
        shift_left,
        1.0,
        0.0,
    )
    out[StepOutput.DT] = step.dt
    out[StepOutput.SPEED] = step.speed
    out[StepOutput.TORQUE] = step.torque
    out[StepOutput.DT_PREV] = step.dt if step.dt > 0.0 else dt_prev


@njit(cache=True, nogil=True)
def _drive_jacobians(p, tab, curvature, seg, lap, slope, closed, start, t0, dp0, jac):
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
    bound, back, trace = lap.bound, lap.back, lap.trace
    n = curvature.shape[0]
    steps = n if closed else n - 1
    x = np.empty(N_INPUTS)
    xp = np.empty(N_INPUTS)
    base = np.empty(N_OUTPUTS)
    pert = np.empty(N_OUTPUTS)
    t_del = t0
    dp = dp0
    err = 0.0
    i = start
    for s in range(steps):
        j = i + 1 if i + 1 < n else 0
        row = trace[i]
        g = row.gear
        shift_left = p.shift_time - row.shift_elapsed if row.shift_dir != 0 else 0.0
        x[StepInput.SPEED] = row.speed
        x[StepInput.TORQUE] = t_del
        x[StepInput.DT_PREV] = dp
        x[StepInput.CURVATURE] = curvature[i]
        x[StepInput.SEGMENT] = seg[i]
        x[StepInput.BACK_NEXT] = back[j]
        _step_outputs(p, tab, x, g, shift_left, base)
        on_bound = row.speed == bound[i]
        for c in range(N_INPUTS):
            if on_bound and c == StepInput.SPEED:
                for r in range(N_OUTPUTS):
                    jac[s, r, c] = 0.0
                continue
            xp[:] = x
            xp[c] = x[c] + _FD_REL * max(abs(x[c]), _FD_FLOOR[c])
            h = xp[c] - x[c]
            if on_bound and c == StepInput.CURVATURE:
                xp[StepInput.SPEED] = x[StepInput.SPEED] + slope[i] * h
            _step_outputs(p, tab, xp, g, shift_left, pert)
            for r in range(N_OUTPUTS):
                jac[s, r, c] = (pert[r] - base[r]) / h
        err = max(err, abs(base[StepOutput.SPEED] - trace[j].speed))
        t_del = base[StepOutput.TORQUE]
        dp = row.dt if row.dt > 0.0 else dp
        i = j
    return err


@njit(cache=True, nogil=True)
def _drive_reverse(jac, start, n, steps, seed, weight, g_kappa, g_seg, g_back):
    """Reverse sweep of the forward pass; returns the adjoint of the start state."""
    # the adjoints of the state the steps carry: speed, delivered torque, previous dt
    lv, lt, lp = seed[0], seed[1], seed[2]
    adj = np.zeros(N_INPUTS)
    for s in range(steps - 1, -1, -1):
        i = (start + s) % n
        j = i + 1 if i + 1 < n else 0
        for c in range(N_INPUTS):
            adj[c] = (
                weight * jac[s, StepOutput.DT, c]
                + lv * jac[s, StepOutput.SPEED, c]
                + lt * jac[s, StepOutput.TORQUE, c]
                + lp * jac[s, StepOutput.DT_PREV, c]
            )
        lv, lt, lp = adj[StepInput.SPEED], adj[StepInput.TORQUE], adj[StepInput.DT_PREV]
        g_kappa[i] += adj[StepInput.CURVATURE]
        g_seg[i] += adj[StepInput.SEGMENT]
        g_back[j] += adj[StepInput.BACK_NEXT]
    out = np.empty(3)
    out[0], out[1], out[2] = lv, lt, lp
    return out


@njit(cache=True, nogil=True)
def _brake_reverse(p, tab, curvature, seg, bound, back, closed, g_back, g_kappa, g_seg):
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
            base = braking_reach(p, tab, v, k, ds)
            hv = _FD_REL * max(v, 1.0)
            hk = _FD_REL * max(abs(k), 1e-4)
            hs = _FD_REL * max(ds, 1e-3)
            g_back[j] += gb * (braking_reach(p, tab, v + hv, k, ds) - base) / hv
            g_kappa[i] += gb * (braking_reach(p, tab, v, k + hk, ds) - base) / hk
            g_seg[i] += gb * (braking_reach(p, tab, v, k, ds + hs) - base) / hs
        else:
            g_bound[i] += gb
    g_bound[start] += g_back[start]
    return g_bound


@njit(cache=True, nogil=True)
def bound_slope(p, tab, curvature):
    """``d bound / d kappa`` at every point of the kernel's bound (0 where the top speed caps
    it; :func:`lapsim.vehicle.envelope.bound_slope_at`). [m^2 s^-1]"""
    n = curvature.shape[0]
    out = np.zeros(n)
    for i in range(n):
        out[i] = bound_slope_at(p, tab, curvature[i])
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
    return float(out.trace["dt"].sum()) if out.status != Status.STALLED else math.inf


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
    gear, shift_dir, torque, dt = trace["gear"], trace["shift_dir"], trace["torque"], trace["dt"]
    p, tab = pv
    n = len(kappa)
    g_kappa, g_seg, g_back = np.zeros(n), np.zeros(n), np.zeros(n)
    if status == Status.STALLED:
        return math.inf, GradientInfo(int(status), 0.0, g_kappa, g_seg)
    steps = n if closed else n - 1
    jac = np.zeros((steps, N_OUTPUTS, N_INPUTS))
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
        t0, dp0 = full_load_torque(p, tab, w0), 0.1
    slope = bound_slope(p, tab, kappa)
    replay_error = _drive_jacobians(p, tab, kappa, seg, out, slope, closed, start, t0, dp0, jac)
    seed = np.zeros(3)
    seed = _drive_reverse(jac, start, n, steps, seed, 1.0, g_kappa, g_seg, g_back)
    if closed:  # periodic start state: its adjoint seeds the end state again
        for _ in range(4):
            if not np.any(seed):
                break
            seed = _drive_reverse(jac, start, n, steps, seed, 0.0, g_kappa, g_seg, g_back)
    g_bound = _brake_reverse(p, tab, kappa, seg, bound, back, closed, g_back, g_kappa, g_seg)
    g_kappa += g_bound * slope
    info = GradientInfo(int(status), replay_error, g_kappa, g_seg)
    return float(dt.sum()), info
