"""Tyre grip response surfaces: a grip factor over tyre pressure and road speed.

:class:`PolynomialGripSurface` and :class:`TableGripSurface` are the two kinds of
:data:`GripSurface` (discriminated by ``kind``) that :class:`lapsim.vehicle.config.Tire` takes
as ``grip_surface``; all names are re-exported by :mod:`lapsim.vehicle.config`.
"""

import logging
from typing import Annotated, Literal

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from lapsim.errors import ConfigError
from lapsim.units import format_quantity
from lapsim.vehicle.quantity import (
    _PRESSURE,
    QuantityField,
    QuantityListField,
    QuantityPairField,
    _fail,
    _Matrix,
    _Model,
    _strictly_increasing,
)

__all__ = ["GRIP_FACTOR_FLOOR", "GripSurface", "PolynomialGripSurface", "TableGripSurface"]

_log = logging.getLogger(__name__)

GRIP_FACTOR_FLOOR = 0.1  # lowest grip factor a surface may return [-]


class _GripSurfaceBase(_Model):
    """Shared checks and clamping of the grip response surfaces."""

    pressure_range: Annotated[
        tuple[float, float], QuantityPairField("Pa", ge=20e3, le=1e6, **_PRESSURE)
    ]
    speed_range: Annotated[tuple[float, float], QuantityPairField("m/s", ge=0, le=200)]

    def _clamped_inputs(self, pressure, speed):
        p = np.asarray(pressure, dtype=float)
        lo, hi = self.pressure_range
        tol = 1e-9 * hi
        if np.any(p < lo - tol) or np.any(p > hi + tol):
            raise ConfigError(
                f"tyre pressure {_pressures(float(np.min(p)))} is outside the grip surface's "
                f"valid range {_pressure_range(self.pressure_range)}"
            )
        v = np.clip(np.asarray(speed, dtype=float), *self.speed_range)
        return np.clip(p, lo, hi), v

    def _raw(self, p, v):  # pragma: no cover - overridden
        raise NotImplementedError

    def factor(self, pressure, speed):
        """Grip factor at a pressure and speed (1.0 at the reference), floored at 0.1.

        Parameters
        ----------
        pressure : float or ndarray
            Tyre pressure, inside ``pressure_range`` (else ConfigError). [Pa]
        speed : float or ndarray
            Road speed; clamped to ``speed_range``. [m/s]

        Returns
        -------
        float or ndarray
            Factor multiplying the friction coefficients, broadcast over the inputs. [-]
        """
        p, v = self._clamped_inputs(pressure, speed)
        f = np.maximum(self._raw(p, v), GRIP_FACTOR_FLOOR)
        return float(f) if f.ndim == 0 else f

    def _check_positive(self) -> None:
        p = np.linspace(*self.pressure_range, 41)[:, None]
        v = np.linspace(*self.speed_range, 41)[None, :]
        with np.errstate(all="ignore"):
            raw = self._raw(p, v)
        if not np.all(np.isfinite(raw)):
            i, j = np.unravel_index(int(np.argmax(~np.isfinite(raw))), raw.shape)
            raise _fail(
                f"must stay finite over pressure_range and speed_range, but it is "
                f"{raw[i, j]} at {_pressures(float(p[i, 0]))} and {v[0, j]:.3g} m/s"
            )
        i, j = np.unravel_index(int(np.argmin(raw)), raw.shape)
        if raw[i, j] <= 0:
            raise _fail(
                f"must stay > 0 over pressure_range and speed_range, but it is {raw[i, j]:.3g} "
                f"at {_pressures(float(p[i, 0]))} and {v[0, j]:.3g} m/s"
            )


def _pressures(p: float) -> str:
    return f"{format_quantity(p, 'psi', digits=4)} ({format_quantity(p, 'kPa', digits=4)})"


def _pressure_range(r: tuple[float, float]) -> str:
    lo = format_quantity(r[0], "psi", digits=4).split()[0]
    return f"{lo}-{format_quantity(r[1], 'psi', digits=4)}"


class PolynomialGripSurface(_GripSurfaceBase):
    """Grip factor as a polynomial in relative pressure and speed.

    ``f(p, v) = sum_ij c[i][j] x^i y^j`` with ``x = (p - pressure_ref) / pressure_ref`` and
    ``y = (v - speed_ref) / speed_ref``; ``c[0][0] = 1`` makes the factor 1 at the reference.

    Attributes
    ----------
    kind : "polynomial"
    pressure_ref : float
        Reference pressure. [Pa]
    speed_ref : float
        Reference speed, > 0. [m/s]
    coefficients : tuple of tuple of float
        ``c[i][j]``, rows by power of x. [-]
    pressure_range : (float, float)
        Declared valid pressure range. [Pa]
    speed_range : (float, float)
        Declared valid speed range; speeds outside are clamped. [m/s]

    >>> s = PolynomialGripSurface(pressure_ref="33 psi", speed_ref=20,
    ...     coefficients=[[1.0, -0.02], [0.0], [-0.64]],
    ...     pressure_range=["17 psi", "35 psi"], speed_range=[0, 70])
    >>> round(s.factor(s.pressure_ref, 20.0), 6)
    1.0
    """

    kind: Literal["polynomial"] = "polynomial"
    pressure_ref: Annotated[float, QuantityField("Pa", ge=20e3, le=1e6, **_PRESSURE)]
    speed_ref: Annotated[float, QuantityField("m/s", gt=0, le=200)]
    coefficients: _Matrix

    @model_validator(mode="after")
    def _check(self) -> "PolynomialGripSurface":
        if not self.coefficients or not all(self.coefficients):
            raise _fail("must be a non-empty list of non-empty rows, e.g. [[1.0]]", "coefficients")
        if self.coefficients[0][0] != 1.0:
            _log.warning(
                "grip surface c[0][0] = %s: the factor is not 1 at the reference",
                self.coefficients[0][0],
            )
        self._check_positive()
        return self

    def _raw(self, p, v):
        x = (p - self.pressure_ref) / self.pressure_ref
        y = (v - self.speed_ref) / self.speed_ref
        total = np.zeros(np.broadcast(x, y).shape)
        for i, row in enumerate(self.coefficients):
            for j, c in enumerate(row):
                if c:
                    total = total + c * x**i * y**j
        return total


class TableGripSurface(_GripSurfaceBase):
    """Grip factor tabulated over pressure and speed, interpolated bilinearly.

    Attributes
    ----------
    kind : "table"
    pressure : tuple of float
        Strictly increasing pressures of the rows. [Pa]
    speed : tuple of float
        Strictly increasing speeds of the columns. [m/s]
    factors : tuple of tuple of float
        ``len(pressure) x len(speed)`` factors, all > 0. The key is ``factor`` in files; the
        attribute is ``factors`` because :meth:`factor` evaluates the surface. [-]
    pressure_range, speed_range : (float, float)
        Declared valid ranges, inside the table. [Pa], [m/s]
    """

    kind: Literal["table"] = "table"
    pressure: Annotated[tuple[float, ...], QuantityListField("Pa", ge=20e3, le=1e6, **_PRESSURE)]
    speed: Annotated[tuple[float, ...], QuantityListField("m/s", ge=0, le=200)]
    factors: _Matrix = Field(alias="factor")

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    @model_validator(mode="after")
    def _check(self) -> "TableGripSurface":
        for key, values in (("pressure", self.pressure), ("speed", self.speed)):
            if len(values) < 2 or not _strictly_increasing(values):
                raise _fail("must have at least 2 strictly increasing values", key)
        shape = (len(self.pressure), len(self.speed))
        if len(self.factors) != shape[0] or any(len(r) != shape[1] for r in self.factors):
            raise _fail(
                f"must have {shape[0]} rows (pressures) of {shape[1]} values (speeds)", "factor"
            )
        if min(min(r) for r in self.factors) <= 0:
            raise _fail("must be > 0 everywhere", "factor")
        for key, (lo, hi), axis in (
            ("pressure_range", self.pressure_range, self.pressure),
            ("speed_range", self.speed_range, self.speed),
        ):
            if lo < axis[0] or hi > axis[-1]:
                raise _fail("must lie inside the table (no extrapolation)", key)
        return self

    def _raw(self, p, v):
        table = np.asarray(self.factors)
        ps, vs = np.asarray(self.pressure), np.asarray(self.speed)
        p, v = np.broadcast_arrays(p, v)
        i = np.clip(np.searchsorted(ps, p) - 1, 0, len(ps) - 2)
        j = np.clip(np.searchsorted(vs, v) - 1, 0, len(vs) - 2)
        tp = (p - ps[i]) / (ps[i + 1] - ps[i])
        tv = (v - vs[j]) / (vs[j + 1] - vs[j])
        return (
            (1 - tp) * (1 - tv) * table[i, j]
            + tp * (1 - tv) * table[i + 1, j]
            + (1 - tp) * tv * table[i, j + 1]
            + tp * tv * table[i + 1, j + 1]
        )


GripSurface = Annotated[PolynomialGripSurface | TableGripSurface, Field(discriminator="kind")]
