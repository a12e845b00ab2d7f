"""When a gear change may begin: the rules that the driver model and the least-time schedule
share (:mod:`lapsim.simulate.driving`, :mod:`lapsim.simulate.gears`).

* A shift begins at least :data:`SHIFT_GAP` after the previous one began: a driver sequences
  gear changes (a blip and a clutch for each down-shift), so four down-shifts never fall into
  a few metres of a braking zone, whatever the gearbox's own shift time.
* A shift that reverses the previous one (a 3-2-3) begins at least :data:`GEAR_HOLD_TIME`
  after it: no gear hunting.
* A down-shift only into a gear whose engine speed is below the rev limit, an up-shift only
  into a gear whose engine speed is at least idle.

Compiled with numba (``register_jitable``); ``p``, ``tab`` are the car's numbers and flat table.
"""

from __future__ import annotations

from lapsim._jit import register_jitable
from lapsim.vehicle.powertrain import at_rev_limit, engine_speed_from_road_speed
from lapsim.vehicle.table import gear_ratio

#: Shortest time between two shifts in opposite directions (stops gear hunting). [s]
GEAR_HOLD_TIME = 1.0
#: Shortest time between the beginnings of two shifts. [s]
SHIFT_GAP = 0.25


@register_jitable
def may_shift(last_dir, since_shift, direction):
    """Whether a shift in ``direction`` (+1 up, -1 down) may begin ``since_shift`` seconds after
    the previous one (in ``last_dir``; 0: none) began."""
    if last_dir == 0:
        return True
    if since_shift < SHIFT_GAP:
        return False
    return direction == last_dir or since_shift >= GEAR_HOLD_TIME


@register_jitable
def can_shift_up(p, tab, speed, gear):
    """Whether there is a gear above ``gear`` (0 = first) whose engine speed at ``speed`` is at
    least idle."""
    if gear + 1 >= p.layout.n_gears:
        return False
    w = engine_speed_from_road_speed(speed, gear_ratio(p, tab, gear + 1), p.wheel_radius)
    return w >= p.idle


@register_jitable
def can_shift_down(p, tab, speed, gear):
    """Whether there is a gear below ``gear`` (0 = first) whose engine speed at ``speed`` is
    below the rev limit."""
    if gear <= 0:
        return False
    w = engine_speed_from_road_speed(speed, gear_ratio(p, tab, gear - 1), p.wheel_radius)
    return not at_rev_limit(p, w)
