"""The wheels' travel along a lap, compiled (:func:`lapsim.vehicle.suspension.lap_travel`
gives the model; this module only its loop, apart so that loading a car, which reads
:mod:`lapsim.vehicle.suspension`, does not load numba)."""

from __future__ import annotations

import numpy as np

from lapsim._jit import njit


@njit(cache=True, nogil=True)
def wheel_travel(
    speed,
    accel_long,
    accel_lat,
    lift,
    balance,
    pitch_per_accel,
    rate_f,
    rate_r,
    gradient,
    track_f,
    track_r,
):
    """Roll angle and the four wheels' compression at each point (see :func:`lap_travel`):
    heave from the downforce ``lift v^2`` shared by ``balance`` and from the pitch moment
    ``pitch_per_accel a_x`` over each axle's wheel rate, plus or minus half the track times
    the roll angle ``gradient a_y``."""
    n = speed.shape[0]
    roll = np.empty(n)
    wheels = np.empty((4, n))
    for i in range(n):
        down = lift * speed[i] * speed[i]
        pitch = pitch_per_accel * accel_long[i]
        heave_f = 0.5 * (down * balance - pitch) / rate_f
        heave_r = 0.5 * (down * (1.0 - balance) + pitch) / rate_r
        phi = gradient * accel_lat[i]
        roll[i] = phi
        wheels[0, i] = heave_f - 0.5 * track_f * phi
        wheels[1, i] = heave_f + 0.5 * track_f * phi
        wheels[2, i] = heave_r - 0.5 * track_r * phi
        wheels[3, i] = heave_r + 0.5 * track_r * phi
    return roll, wheels
