"""How fast the engine's delivered torque follows the throttle: the throttle lag and, for a
turbocharged engine, the boost build-up.

The delivered torque ``T`` moves towards the full-load torque ``T_full`` of the engine speed
once the throttle is floored. Without a turbocharger it is one first-order lag with the
throttle's time constant ``tau_t``. With one (:class:`Turbo`), the share ``b`` of the full-load
torque that comes from boost builds up more slowly, with the throttle's lag plus the boost's
own time constant ``tau_b(w)``, which depends on the engine speed ``w``: at and above the spool
speed ``w_s`` the turbine has the exhaust flow to spool quickly (``tau_b = tau_s``); below it
the time constant rises linearly to ``tau_0`` at idle. Over a step of ``dt`` with the engine
at ``w`` the delivered share of the remaining gap is::

    T(t + dt) = T + (T_full - T) * (1 - (1 - b) exp(-dt / tau_t) - b exp(-dt / (tau_t + tau_b(w))))

(each lag's part of the gap in proportion to its share: one state, the delivered torque,
carries both). A torque cut (braking, a lift) loses both parts; during a gear change the torque
before it is kept (a flat-foot shift keeps the boost).

What this leaves out: boost that depends on load and not only on engine speed (a part-throttle
cruise before a straight has less boost than the model's), wastegate and anti-lag strategies,
and the heat soak of the intercooler.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import model_validator

from lapsim._jit import register_jitable
from lapsim.vehicle.quantity import _ROTATION, QuantityField, _fail, _Model, _num


class Turbo(_Model):
    """A turbocharger's boost build-up (see the module text for the model).

    Attributes
    ----------
    spool_speed : float
        Engine speed from which the boost builds up with ``time_constant``; checked against the
        engine's idle speed and rev limit. [rad/s]
    boost_share : float
        Share of the full-load torque that comes from boost, in (0, 1). [-]
    time_constant : float
        Boost build-up time constant at and above ``spool_speed`` (on top of the throttle's). [s]
    time_constant_idle : float
        Boost build-up time constant at idle speed, at least ``time_constant``; linear in
        engine speed up to the spool speed. [s]
    """

    spool_speed: Annotated[float, QuantityField("rad/s", ge=30, le=3000, **_ROTATION)]
    boost_share: Annotated[float, QuantityField("1", gt=0, lt=1, hints=("%",))]
    time_constant: Annotated[float, QuantityField("s", ge=0, le=5, hints=("ms",))]
    time_constant_idle: Annotated[float, QuantityField("s", ge=0, le=10, hints=("ms",))]

    @model_validator(mode="after")
    def _check(self) -> Turbo:
        if self.time_constant_idle < self.time_constant:
            raise _fail(
                f"= {_num(self.time_constant_idle)} s must be at least time_constant "
                f"({_num(self.time_constant)} s): the boost builds up no faster at idle than "
                "when spooled",
                key="time_constant_idle",
            )
        return self


@register_jitable
def boost_time_constant(p, engine_speed):
    """The boost build-up time constant ``tau_b(w)`` at an engine speed (0 without a turbo).

    ``p`` a :class:`~lapsim.vehicle.params.VehicleParams`. [s]

    >>> from types import SimpleNamespace
    >>> car = SimpleNamespace(boost_share=0.4, boost_tau=0.2, boost_tau_idle=1.0,
    ...                       spool_speed=400.0, idle=100.0)
    >>> [round(boost_time_constant(car, w), 6) for w in (50.0, 100.0, 250.0, 400.0, 700.0)]
    [1.0, 1.0, 0.6, 0.2, 0.2]
    """
    if p.boost_share <= 0.0:
        return 0.0
    if engine_speed >= p.spool_speed:
        return p.boost_tau
    span = p.spool_speed - p.idle
    below = 1.0 if span <= 0.0 else min((p.spool_speed - engine_speed) / span, 1.0)
    return p.boost_tau + (p.boost_tau_idle - p.boost_tau) * below


@register_jitable
def _decay(dt, tau):
    """``exp(-dt / tau)``: the share of a first-order lag's gap left after ``dt``."""
    if tau <= 0.0:
        return 0.0
    return math.exp(-dt / tau)


@register_jitable
def torque_build_up(p, dt, engine_speed):
    """Share of the gap to the full-load torque that the engine closes in ``dt`` seconds at
    ``engine_speed`` [rad/s] with the throttle floored (1 = at once). [-]

    >>> from types import SimpleNamespace
    >>> na = SimpleNamespace(throttle_tau=0.1, boost_share=0.0)
    >>> round(torque_build_up(na, 0.1, 500.0), 6)  # 1 - exp(-1)
    0.632121
    >>> turbo = SimpleNamespace(throttle_tau=0.1, boost_share=0.5, boost_tau=0.1,
    ...                         boost_tau_idle=0.1, spool_speed=300.0, idle=100.0)
    >>> round(torque_build_up(turbo, 0.1, 500.0), 6)  # 1 - exp(-1) / 2 - exp(-0.5) / 2
    0.512795
    """
    lag = _decay(dt, p.throttle_tau)
    b = p.boost_share
    if b <= 0.0:
        return 1.0 - lag
    boost_lag = _decay(dt, p.throttle_tau + boost_time_constant(p, engine_speed))
    return 1.0 - (1.0 - b) * lag - b * boost_lag


@register_jitable
def lags(p):
    """Whether the delivered torque lags the throttle at all (a time constant > 0)."""
    if p.throttle_tau > 0.0:
        return True
    return p.boost_share > 0.0 and p.boost_tau_idle > 0.0
