"""The car's tables as one flat array, and how to read them.

The compiled kernel reads every table of a car (gear ratios, torque curve, grip factors, slip
angles, the limit envelope of :mod:`lapsim.vehicle.envelope`) from one float64 array,
:attr:`lapsim.vehicle.params.PackedVehicle.table`, at the places a :class:`TableLayout` names.
One array, not a record of several: numba counts the references of every array a compiled
function is given and of every array it takes out of a record, at every call, with atomic
operations. Measured on this project's kernel (numba 0.68), a function given a record of seven
arrays spent about 200 ns a call on that alone, and most of the old kernel's time went there;
a function given one array pays nothing measurable. So the physics functions take ``(p, tab)``:
``p`` the car's numbers (:class:`~lapsim.vehicle.params.VehicleParams`, whose ``layout`` is a
:class:`TableLayout`) and ``tab`` its table; nothing reads ``tab`` but the functions here and in
:mod:`lapsim.vehicle.envelope`, by the layout's names.
"""

from __future__ import annotations

from typing import NamedTuple

from lapsim._jit import register_jitable


class TableLayout(NamedTuple):
    """Where each table of a car lies in its flat table (index of the first value) and how it
    is sampled. The envelope's part is filled in by :func:`lapsim.vehicle.envelope.build`."""

    n_gears: int  # gears [-]
    ratios: int  # overall ratio of each gear [-]
    n_curve: int  # points of the full-load torque curve [-]
    curve_speed: int  # its engine speeds, increasing [rad s^-1]
    curve_torque: int  # its torques [N m]
    n_curve_index: int  # cells of the curve's index (uniform in engine speed) [-]
    curve_index_step: float  # their width [rad s^-1]
    curve_index: int  # the curve's segment at the start of each cell [-]
    up_from: int  # per gear, the least speed at which the next gear can give more drive
    #               force (no up-shift for force below it; inf in top gear) [m s^-1]
    down_below: int  # per gear, the most speed at which the gear below can give more drive
    #                  force by the driver model's hysteresis (-inf in first) [m s^-1]
    grip_step: float  # speed step of the grip factor tables, from 0 [m s^-1]
    n_grip: int  # their points [-]
    grip_front: int  # grip factor of the front tyres at their pressure [-]
    grip_rear: int  # ... of the rear tyres [-]
    n_slip: int  # points of the slip-angle table over the used share 0 .. 1 [-]
    slip: int  # slip angle at each share (zeros: no slip model) [rad]
    has_slip: bool  # whether the car has a slip model (a Magic Formula tyre)
    # the limit envelope (lapsim.vehicle.envelope); -1 / 0 until it is built
    bound_x0: float  # first node of the bound table in x = |kappa|^-1/2 [m^1/2]
    bound_dx: float  # its step [m^1/2]
    n_bound: int  # its nodes [-]
    bound_speed: int  # the speed bound at each node [m s^-1]
    bound_slope: int  # d bound / dx at each node [m^1/2 s^-1]
    bound_kappa_cap: float  # |kappa| at or below which the top speed is the bound [1/m]
    env_step: float  # speed step of the envelope grid, from 0 [m s^-1]
    n_env_speed: int  # its speeds [-]
    n_env_ellipse: int  # its ellipse factors, 0 .. 1 [-]
    accel_lat_max: int  # coasting lateral acceleration limit at each speed [m s^-2]
    brake_front: int  # largest brake force the front tyres allow at each node [N]
    brake_rear: int  # ... the rear tyres [N]
    drive_front: int  # largest drive force the front tyres allow at each node [N]
    drive_rear: int  # ... the rear tyres [N]
    resistance: int  # cornering resistance at each (speed, ellipse factor); -1: closed form [N]


@register_jitable
def uniform_at(tab, start, count, step, x):
    """Linear interpolation in ``count`` values of ``tab`` from ``start``, sampled at 0, step,
    2 step, ...; beyond the ends the end values hold."""
    pos = x / step
    if pos <= 0.0:
        return tab[start]
    i = int(pos)
    if i >= count - 1:
        return tab[start + count - 1]
    frac = pos - i
    return tab[start + i] + frac * (tab[start + i + 1] - tab[start + i])


@register_jitable
def sorted_at(tab, xs, ys, count, x, outside):
    """Linear interpolation at ``x`` in the table of ``count`` increasing abscissae at ``xs``
    and ordinates at ``ys`` (indices into ``tab``); ``outside`` beyond either end."""
    if x < tab[xs] or x > tab[xs + count - 1]:
        return outside
    lo = 0
    hi = count - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tab[xs + mid] <= x:
            lo = mid
        else:
            hi = mid
    span = tab[xs + hi] - tab[xs + lo]
    if span <= 0.0:
        return tab[ys + lo]
    frac = (x - tab[xs + lo]) / span
    return tab[ys + lo] + frac * (tab[ys + hi] - tab[ys + lo])


@register_jitable
def gear_ratio(p, tab, gear):
    """Overall ratio of ``gear`` (0 = first): gear ratio times primary and final drive. [-]"""
    return tab[p.layout.ratios + gear]


@register_jitable
def full_load_torque(p, tab, engine_speed):
    """Full-load engine torque at ``engine_speed`` from the car's torque curve (0 outside
    it), as :func:`lapsim.vehicle.powertrain.engine_torque` gives it (the same segment and
    arithmetic; the segment found from the curve's index, :func:`curve_index`). [N m]"""
    lay = p.layout
    xs = lay.curve_speed
    n = lay.n_curve
    if engine_speed < tab[xs] or engine_speed > tab[xs + n - 1]:
        return 0.0
    k = int((engine_speed - tab[xs]) / lay.curve_index_step)
    if k > lay.n_curve_index - 1:
        k = lay.n_curve_index - 1
    lo = int(tab[lay.curve_index + k])
    while lo < n - 2 and tab[xs + lo + 1] <= engine_speed:
        lo += 1
    ys = lay.curve_torque
    span = tab[xs + lo + 1] - tab[xs + lo]
    if span <= 0.0:
        return tab[ys + lo]
    frac = (engine_speed - tab[xs + lo]) / span
    return tab[ys + lo] + frac * (tab[ys + lo + 1] - tab[ys + lo])


#: Most cells of a torque curve's index. [-]
CURVE_INDEX_CELLS = 4096


def curve_index(speeds) -> tuple[float, list[int]]:
    """An index of a torque curve's increasing engine ``speeds`` for :func:`full_load_torque`:
    the cell width (at most the narrowest segment's, unless that would need more than
    :data:`CURVE_INDEX_CELLS` cells) and, for each cell, the segment that holds its start. A
    lookup starts at its cell's segment and moves up a segment or two at most."""
    import numpy as np

    x = np.asarray(speeds, dtype=float)
    span = float(x[-1] - x[0])
    widths = np.diff(x)
    narrow = float(widths[widths > 0].min()) if np.any(widths > 0) else max(span, 1.0)
    step = max(narrow, span / CURVE_INDEX_CELLS, 1e-12)
    cells = max(int(span / step) + 1, 1)
    starts = x[0] + step * np.arange(cells)
    segment = np.clip(np.searchsorted(x, starts, side="right") - 1, 0, max(len(x) - 2, 0))
    return step, [int(s) for s in segment]


@register_jitable
def speed_grip(p, tab, speed):
    """Grip factors of the front and of the rear tyres at ``speed`` (the pressure/speed
    response surface at each axle's pressure): ``(front, rear)``. [-]"""
    lay = p.layout
    return (
        uniform_at(tab, lay.grip_front, lay.n_grip, lay.grip_step, speed),
        uniform_at(tab, lay.grip_rear, lay.n_grip, lay.grip_step, speed),
    )


@register_jitable
def slip_angle(p, tab, usage):
    """Slip angle of an axle's tyres when they give the share ``usage`` of their peak lateral
    force (0 for a car without a slip model). [rad]"""
    lay = p.layout
    return uniform_at(tab, lay.slip, lay.n_slip, 1.0 / (lay.n_slip - 1), min(usage, 1.0))
