"""Full-load engine torque curves: tables and their synthesis from published peaks.

:class:`TorqueCurve` is the ``torque_curve`` of :class:`lapsim.vehicle.config.Engine`;
:func:`synthesize_torque_curve` builds its table from a :class:`TorqueSynthesis`. All names
are re-exported by :mod:`lapsim.vehicle.config`.
"""

import math
from collections.abc import Sequence
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import model_validator

from lapsim.units import describe_dimension, format_quantity, is_bare_number, unit_factor
from lapsim.vehicle.quantity import (
    _ROTATION,
    QuantityField,
    QuantityListField,
    TextField,
    _fail,
    _Model,
    _strictly_increasing,
)

__all__ = ["TorqueCurve", "TorqueSynthesis", "synthesize_torque_curve"]


def _finite_bare(x: Any) -> bool:
    """A bare finite number (a non-finite one is left for the "finite" message)."""
    if not is_bare_number(x):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


class TorqueSynthesis(_Model):
    """Published peaks from which a smooth full-load torque curve is synthesized.

    Attributes
    ----------
    peak_power : float
        Published peak power. [W]
    peak_power_speed : float
        Engine speed of the peak power. [rad/s]
    peak_torque : float
        Published peak torque. [N m]
    peak_torque_speed : float
        Engine speed of the peak torque, < ``peak_power_speed``. [rad/s]
    idle_torque_fraction : float, default 0.65
        Torque at idle as a share of the peak torque. [-]
    """

    peak_power: Annotated[
        float, QuantityField("W", ge=1e3, le=5e6, display="kW", hints=("kW", "hp"))
    ]
    peak_power_speed: Annotated[float, QuantityField("rad/s", ge=30, le=3000, **_ROTATION)]
    peak_torque: Annotated[float, QuantityField("N*m", gt=0, le=20e3)]
    peak_torque_speed: Annotated[float, QuantityField("rad/s", ge=30, le=3000, **_ROTATION)]
    idle_torque_fraction: Annotated[float, QuantityField("1", gt=0, le=1, hints=("%",))] = 0.65


class TorqueCurve(_Model):
    """Full-load engine torque against engine speed (interpolated linearly).

    In a file: either a table ``speed = [...]``, ``torque = [...]`` (items are SI numbers or
    strings with units; ``speed_unit = "rpm"`` / ``torque_unit = "lbf*ft"`` give the unit of
    bare numbers in that table), or ``[engine.torque_curve.synthesize]`` with published peaks.
    The resolved table is stored either way.

    Attributes
    ----------
    speed : tuple of float
        Strictly increasing engine speeds. [rad/s]
    torque : tuple of float
        Torque at each speed, >= 0. [N m]
    synthetic : bool
        True when the curve is not a measurement.
    note : str
        Provenance of the curve.
    synthesize : TorqueSynthesis or None
        The peaks a synthetic curve was built from.
    """

    speed: Annotated[
        tuple[float, ...] | None, QuantityListField("rad/s", ge=0, le=3000, **_ROTATION)
    ] = None
    torque: Annotated[tuple[float, ...] | None, QuantityListField("N*m", ge=0, le=20e3)] = None
    synthetic: bool = False
    note: Annotated[str, TextField(2000)] = ""
    synthesize: TorqueSynthesis | None = None

    INPUT_KEYS: ClassVar[tuple[str, ...]] = ("speed_unit", "torque_unit")  # file-only keys

    @model_validator(mode="before")
    @classmethod
    def _apply_unit_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        for key, name, si in (("speed_unit", "speed", "rad/s"), ("torque_unit", "torque", "N*m")):
            if key not in data:
                continue
            unit = data.pop(key)
            try:
                if not isinstance(unit, str):
                    raise ValueError
                unit_factor(unit, si)
            except ValueError:
                raise _fail(
                    f"must be the unit of {describe_dimension(si)}, got {unit!r}", key
                ) from None
            items = data.get(name)
            if isinstance(items, (list, tuple)):
                data[name] = [f"{x} {unit}" if _finite_bare(x) else x for x in items]
        if data.get("synthesize") is not None:
            if data.get("synthetic") is False:
                raise _fail("cannot be false for a synthesized curve", "synthetic")
            data["synthetic"] = True
        return data

    @model_validator(mode="after")
    def _check(self) -> "TorqueCurve":
        if self.speed is None and self.torque is None:
            if self.synthesize is None:
                raise _fail("needs a table (speed and torque) or a [synthesize] request")
            return self
        if self.speed is None and self.synthesize is not None:
            return self  # torque values for the synthesized speeds: resolved by Engine
        if self.speed is None or self.torque is None:
            raise _fail(
                "needs both speed and torque lists", "torque" if self.torque is None else "speed"
            )
        if len(self.speed) != len(self.torque):
            raise _fail(f"has {len(self.speed)} speeds but {len(self.torque)} torques")
        if len(self.speed) < 2 or not _strictly_increasing(self.speed):
            raise _fail("must have at least 2 strictly increasing speeds", "speed")
        return self

    def torque_at(self, speed):
        """Full-load torque [N m] at engine ``speed`` [rad/s]; end values held outside."""
        assert self.speed is not None and self.torque is not None  # the table, as in an Engine
        return np.interp(speed, self.speed, self.torque)


def synthesize_torque_curve(
    spec: TorqueSynthesis, idle_speed: float, rev_limit: float, *, step: float = math.pi * 10 / 3
) -> tuple[np.ndarray, np.ndarray, str]:
    """Build a smooth full-load torque table that reproduces published peaks exactly.

    Shape (an assumption, not a measurement): from idle the torque rises as a parabola from
    ``idle_torque_fraction * peak_torque`` to the peak torque with zero slope; it then falls
    monotonically so that the power reaches ``peak_power`` at ``peak_power_speed`` with zero
    slope (power-law or cubic Hermite fall); past the power peak the power falls
    quadratically, continuing the curvature, by at most half at the rev limit.

    Parameters
    ----------
    spec : TorqueSynthesis
        Published peaks.
    idle_speed : float
        First speed of the table. [rad/s]
    rev_limit : float
        Last speed of the table, >= ``peak_power_speed``. [rad/s]
    step : float, optional
        Largest spacing of the table (100 rpm by default). [rad/s]

    Returns
    -------
    speed : ndarray
        [rad/s]
    torque : ndarray
        [N m]
    note : str
        Provenance text for :attr:`TorqueCurve.note`.

    Raises
    ------
    ValueError
        If the peaks are inconsistent (e.g. the power at the torque peak exceeds the peak power).
    """
    w_i, w_r = idle_speed, rev_limit
    w_t, w_p = spec.peak_torque_speed, spec.peak_power_speed
    t_max, p_max = spec.peak_torque, spec.peak_power
    t_p = p_max / w_p
    rpm = lambda w: format_quantity(w, "rpm", digits=5)  # noqa: E731
    # a rev limit within rounding of the peak power speed (a computed value, a sweep's point)
    # is the peak power speed
    if not w_i < w_t < w_p <= w_r * (1.0 + 1e-12):
        raise ValueError(
            f"needs idle_speed < peak_torque_speed < peak_power_speed <= rev_limit, got "
            f"{rpm(w_i)}, {rpm(w_t)}, {rpm(w_p)}, {rpm(w_r)}"
        )
    if not t_p < t_max:
        raise ValueError(
            f"peak_power at peak_power_speed means {t_p:.1f} N*m there, not less than "
            f"peak_torque {t_max:.1f} N*m"
        )
    if not t_max * w_t < p_max:
        raise ValueError(
            f"the power at the peak torque ({t_max * w_t / 1e3:.1f} kW) is not below peak_power "
            f"({p_max / 1e3:.1f} kW)"
        )
    drop, h = t_max - t_p, w_p - w_t
    k = t_p * h / (w_p * drop)  # end slope of the normalized fall, g'(1)
    if k > 3.0:
        g = lambda u: u**k  # noqa: E731
        g2_end = k * (k - 1.0)
    else:  # cubic Hermite with g'(0) = 0, g'(1) = k: monotone for k <= 3
        g = lambda u: 3 * u**2 - 2 * u**3 + k * (u**3 - u**2)  # noqa: E731
        g2_end = 4.0 * k - 6.0
    curvature = 2.0 * t_p / w_p + w_p * drop * g2_end / h**2  # -d2P/dw2 at the power peak
    span = w_r - w_p
    if span > 0 and (curvature <= 0 or 0.5 * curvature * span**2 > 0.5 * p_max):
        curvature = p_max / span**2 if curvature > 0 else 0.2 * p_max / span**2

    def grid(a: float, b: float) -> np.ndarray:
        n = max(2, math.ceil((b - a) / step - 1e-9))
        return np.linspace(a, b, n + 1)

    w1, w2 = grid(w_i, w_t), grid(w_t, w_p)
    t1 = t_max * (1.0 - (1.0 - spec.idle_torque_fraction) * ((w_t - w1) / (w_t - w_i)) ** 2)
    t2 = t_max - drop * g((w2 - w_t) / h)
    t2[-1] = t_p
    speed, torque = [w1, w2[1:]], [t1, t2[1:]]
    if span > 0:
        w3 = grid(w_p, w_r)[1:]
        speed.append(w3)
        torque.append((p_max - 0.5 * curvature * (w3 - w_p) ** 2) / w3)
    speed_a, torque_a = np.concatenate(speed), np.concatenate(torque)
    power = speed_a * torque_a
    i_p = int(np.argmax(power))
    if (
        abs(speed_a[i_p] - w_p) > 0.01 * w_p
        or abs(power[i_p] - p_max) > 0.01 * p_max
        or abs(torque_a.max() - t_max) > 0.01 * t_max
    ):
        raise ValueError("cannot build a smooth curve through these peaks; check them")
    note = (
        f"synthesized by lapsim from published peaks {format_quantity(p_max, 'kW', digits=4)} "
        f"({format_quantity(p_max, 'hp', digits=4)}) at {rpm(w_p)} and "
        f"{format_quantity(t_max, 'N*m', digits=4)} "
        f"({format_quantity(t_max, 'lbf*ft', digits=4)}) at {rpm(w_t)}; the shape between "
        "them is an assumption, not a measurement"
    )
    return speed_a, torque_a, note


def _peak_power(
    speed: Sequence[float], torque: Sequence[float], limit: float
) -> tuple[float, float]:
    """Peak of speed * torque(speed) for linear torque interpolation up to ``limit``."""
    w = np.asarray(speed, dtype=float)
    t = np.asarray(torque, dtype=float)
    inside = w < limit
    t_lim = float(np.interp(limit, w, t))
    w = np.append(w[inside], limit)
    t = np.append(t[inside], t_lim)
    best = (float(w[0] * t[0]), float(w[0]))
    for w0, w1, t0, t1 in zip(w[:-1], w[1:], t[:-1], t[1:], strict=True):
        candidates = [w1]
        slope = (t1 - t0) / (w1 - w0)
        if slope < 0:
            w_star = 0.5 * (w0 - t0 / slope)  # d/dw [w (t0 + slope (w - w0))] = 0
            if w0 < w_star < w1:
                candidates.append(w_star)
        for c in candidates:
            p = c * (t0 + slope * (c - w0))
            if p > best[0]:
                best = (float(p), float(c))
    return best
