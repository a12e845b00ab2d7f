"""Validated powertrain description: the engine at full load and the driveline (gearbox, final
drive, shift time), frozen pydantic models, SI inside (see :mod:`lapsim.vehicle.config`, which
assembles them into a :class:`~lapsim.vehicle.config.Vehicle`; the rules that use them are in
:mod:`lapsim.vehicle.powertrain`).
"""

import itertools
from typing import Annotated, Literal

import numpy as np
from pydantic import field_validator, model_validator

from lapsim.units import format_quantity
from lapsim.vehicle.engine_curve import TorqueCurve, _peak_power, synthesize_torque_curve
from lapsim.vehicle.quantity import (
    _ROTATION,
    QuantityField,
    QuantityListField,
    _fail,
    _Model,
    _num,
    _Ratio,
)
from lapsim.vehicle.response import Turbo

#: Most gear ratios of a gearbox (road cars have up to 10, lorries more but not here). [-]
MAX_GEARS = 12


# --- engine --------------------------------------------------------------------------------


class Engine(_Model):
    """Internal-combustion engine at full load.

    Attributes
    ----------
    torque_curve : TorqueCurve
        Full-load torque; must reach ``rev_limit``.
    idle_speed : float
        Idle speed. [rad/s]
    rev_limit : float
        Rev limit, > ``idle_speed``. [rad/s]
    throttle_time_constant : float, default 0.05
        First-order lag of the delivered torque. [s]
    turbo : Turbo or None
        A turbocharger's boost build-up (:mod:`lapsim.vehicle.response`); None: no boost lag.
    """

    torque_curve: TorqueCurve
    idle_speed: Annotated[float, QuantityField("rad/s", ge=30, le=2000, **_ROTATION)]
    rev_limit: Annotated[float, QuantityField("rad/s", ge=100, le=3000, **_ROTATION)]
    throttle_time_constant: Annotated[float, QuantityField("s", ge=0, le=2, hints=("ms",))] = 0.05
    turbo: Turbo | None = None

    @model_validator(mode="after")
    def _check(self) -> "Engine":
        if not self.idle_speed < self.rev_limit:
            raise _fail(
                f"= {format_quantity(self.rev_limit, 'rpm', digits=5)} must be above idle_speed "
                f"({format_quantity(self.idle_speed, 'rpm', digits=5)})",
                key="rev_limit",
            )
        if self.turbo is not None and not (
            self.idle_speed < self.turbo.spool_speed <= self.rev_limit
        ):
            raise _fail(
                f"= {format_quantity(self.turbo.spool_speed, 'rpm', digits=5)} must be above "
                f"idle_speed ({format_quantity(self.idle_speed, 'rpm', digits=5)}) and at most "
                f"rev_limit ({format_quantity(self.rev_limit, 'rpm', digits=5)})",
                key="turbo.spool_speed",
            )
        curve = self.torque_curve
        if curve.synthesize is not None:
            resolved = self._resolve_synthesis(curve)
            if resolved is not curve:
                object.__setattr__(self, "torque_curve", resolved)  # frozen: set once, here
        speed = self.torque_curve.speed
        assert speed is not None  # a table given, or filled in from the synthesis
        top = speed[-1]
        if top < self.rev_limit * (1 - 1e-12):
            raise _fail(
                f"ends at {format_quantity(top, 'rpm', digits=5)}, below rev_limit "
                f"{format_quantity(self.rev_limit, 'rpm', digits=5)}; extend the table to the "
                "rev limit",
                key="torque_curve.speed",
            )
        return self

    def _resolve_synthesis(self, curve: TorqueCurve) -> TorqueCurve:
        """The curve with its table filled in from ``curve.synthesize``.

        An explicit table given with the request wins (e.g. an override of
        ``engine.torque_curve.torque``; torque alone keeps the synthesized speeds). The request
        is kept only while the table still matches it, so ``model_dump`` round-trips.
        """
        assert curve.synthesize is not None  # called only for a synthesis request
        try:
            speed, torque, note = synthesize_torque_curve(
                curve.synthesize, self.idle_speed, self.rev_limit
            )
        except ValueError as exc:
            raise _fail(str(exc), "torque_curve.synthesize") from None
        if curve.speed is None and curve.torque is None:
            return curve.model_copy(
                update={
                    "speed": tuple(float(x) for x in speed),
                    "torque": tuple(float(x) for x in torque),
                    "note": curve.note or note,
                }
            )
        if curve.speed is None:
            assert curve.torque is not None  # not both None (above)
            if len(curve.torque) != len(speed):
                raise _fail(
                    f"has {len(curve.torque)} values, but the synthesized table has "
                    f"{len(speed)} speeds",
                    "torque_curve.torque",
                )
            curve = curve.model_copy(update={"speed": tuple(float(x) for x in speed)})
        assert curve.speed is not None and curve.torque is not None  # TorqueCurve._check
        same = (
            len(curve.speed) == len(speed)
            and np.allclose(curve.speed, speed, rtol=1e-9, atol=0)
            and np.allclose(curve.torque, torque, rtol=1e-9, atol=1e-12)
        )
        if same:
            return curve if curve.note else curve.model_copy(update={"note": note})
        edited = f"{curve.note or note}; table edited after synthesis"
        return curve.model_copy(update={"synthesize": None, "note": edited})

    def torque(self, speed):
        """Full-load torque at an engine speed. ``speed`` [rad/s]; returns [N m]."""
        return self.torque_curve.torque_at(speed)

    @property
    def power_peak(self) -> float:
        """Peak power up to the rev limit. [W]"""
        curve = self.torque_curve
        assert curve.speed is not None and curve.torque is not None  # resolved by _check
        return _peak_power(curve.speed, curve.torque, self.rev_limit)[0]

    @property
    def power_peak_speed(self) -> float:
        """Engine speed of the peak power. [rad/s]"""
        curve = self.torque_curve
        assert curve.speed is not None and curve.torque is not None  # resolved by _check
        return _peak_power(curve.speed, curve.torque, self.rev_limit)[1]


# --- driveline -----------------------------------------------------------------------------


class Transmission(_Model):
    """Gearbox and final drive.

    Attributes
    ----------
    gear_ratios : tuple of float
        Gearbox ratios, 1st first, strictly decreasing, > 0; at most :data:`MAX_GEARS`. [-]
    primary_ratio : float, default 1
        Primary reduction (crank to gearbox), e.g. on motorcycle engines. [-]
    final_drive : float
        Final-drive ratio. [-]
    efficiency : float, default 0.9
        Driveline efficiency, in (0, 1]. [-]
    shift_time : float, default 0.1
        Time without drive torque during a shift. [s]
    driven_axle : "front", "rear" or "all"
    launch_speed : float or None
        Clutch-slip engine speed for standing starts; None means 1.5 * idle. [rad/s]
    """

    gear_ratios: Annotated[
        tuple[float, ...], QuantityListField("1", gt=0, le=20, max_items=MAX_GEARS)
    ]
    primary_ratio: _Ratio = 1.0
    final_drive: _Ratio
    efficiency: Annotated[float, QuantityField("1", gt=0, le=1, hints=("%",))] = 0.9
    shift_time: Annotated[float, QuantityField("s", ge=0, le=2, hints=("ms",))] = 0.1
    driven_axle: Literal["front", "rear", "all"]
    launch_speed: Annotated[float | None, QuantityField("rad/s", ge=30, le=3000, **_ROTATION)] = (
        None
    )

    @field_validator("gear_ratios")
    @classmethod
    def _decreasing(cls, ratios: tuple[float, ...]) -> tuple[float, ...]:
        if not ratios:
            raise _fail("must list at least one gear ratio")
        if not all(b < a for a, b in itertools.pairwise(ratios)):
            shown = ", ".join(_num(r) for r in ratios)
            raise _fail(f"must be strictly decreasing (1st gear first), got [{shown}]")
        return ratios

    @property
    def overall_ratios(self) -> np.ndarray:
        """Engine-to-wheel ratio of each gear: gear * primary * final drive. [-]"""
        return np.asarray(self.gear_ratios) * self.primary_ratio * self.final_drive
