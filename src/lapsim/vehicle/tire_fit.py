"""A tyre grip surface fitted to measurements: ``lapsim fit-tire``.

The measured friction coefficient ``mu`` at pressure ``p``, speed ``v`` and (optionally) load
``Fz`` is fitted by linear least squares to

    mu = mu_0 (f(x, y) + k z),   f = 1 + c01 y + c02 y^2 + c10 x + c11 x y + c20 x^2

with ``x = (p - p_ref) / p_ref``, ``y = (v - v_ref) / v_ref`` and ``z = (Fz - Fz_ref) /
Fz_ref`` about the medians of the data: the polynomial surface of
:class:`lapsim.vehicle.grip_surface.PolynomialGripSurface` (factor 1 at the reference) with its
pressure x speed term, times the tyre's friction ``mu_0`` at the reference, and the tyre's
load sensitivity ``k`` (``Tire.load_sensitivity``; the product is linearized in the fit). The
surface's valid ranges are those of the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lapsim.errors import ConfigError
from lapsim.vehicle.grip_surface import PolynomialGripSurface

#: Fewest measurements for the six terms of the surface (and the load's).
MIN_POINTS = 8
#: Fewest distinct pressures and speeds (a quadratic in each).
MIN_DISTINCT = 3


@dataclass(frozen=True)
class TireFit:
    """A fitted surface and how well it fits."""

    surface: PolynomialGripSurface
    mu: float  # friction coefficient at the reference pressure, speed and load [-]
    load_ref: float | None  # [N]
    load_sensitivity: float | None  # [-]
    r_squared: float  # [-]
    rms: float  # root-mean-square residual of the friction coefficient [-]
    max_residual: float  # [-]
    points: int
    residuals: np.ndarray  # measured less fitted, one per point [-]

    def predict(self, pressure, speed, load=None) -> np.ndarray:
        """The fitted friction coefficient [-] at pressures [Pa] (inside the range), speeds
        [m/s] and loads [N]."""
        f = np.asarray(self.surface.factor(pressure, speed), dtype=float)
        if self.load_ref is not None and load is not None:
            f = f + float(self.load_sensitivity or 0.0) * (np.asarray(load) / self.load_ref - 1)
        return self.mu * f


def fit_grip_surface(
    pressure: np.ndarray, speed: np.ndarray, mu: np.ndarray, load: np.ndarray | None = None
) -> TireFit:
    """Fit the surface of the module's text to measured ``mu`` [-] at ``pressure`` [Pa],
    ``speed`` [m/s] and ``load`` [N]. Too few or too alike measurements are errors that say
    what is missing."""
    p, v, m = (np.asarray(a, dtype=float) for a in (pressure, speed, mu))
    n = p.size
    if n < MIN_POINTS:
        raise ConfigError(f"{n} measurements: the surface needs at least {MIN_POINTS}")
    for name, values in (("pressures", p), ("speeds", v)):
        distinct = np.unique(np.round(values, 9)).size
        if distinct < MIN_DISTINCT:
            raise ConfigError(
                f"{distinct} distinct {name}: a quadratic in each needs at least {MIN_DISTINCT}"
            )
    if np.any(m <= 0.0):
        raise ConfigError("friction coefficients must be > 0")
    p_ref, v_ref = float(np.median(p)), float(np.median(v))
    if v_ref <= 0.0:
        v_ref = float(np.max(v))
    x, y = (p - p_ref) / p_ref, (v - v_ref) / v_ref
    columns = [np.ones(n), y, y * y, x, x * y, x * x]
    load_ref = None
    if load is not None:
        fz = np.asarray(load, dtype=float)
        load_ref = float(np.median(fz))
        if load_ref <= 0.0 or np.unique(np.round(fz, 6)).size < 2:
            raise ConfigError("load_n: needs at least 2 distinct loads > 0 to fit its effect")
        columns.append(fz / load_ref - 1.0)
    a = np.column_stack(columns)
    coef, _, rank, _ = np.linalg.lstsq(a, m, rcond=None)
    if rank < a.shape[1]:
        raise ConfigError(
            "the measurements do not determine every term (pressure and speed vary together?): "
            "measure several speeds at each of several pressures"
        )
    mu0 = float(coef[0])
    if mu0 <= 0.0:
        raise ConfigError(f"the fit gives a friction coefficient of {mu0:.3g} at the reference")
    c = coef / mu0
    coefficients = [[1.0, float(c[1]), float(c[2])], [float(c[3]), float(c[4])], [float(c[5])]]
    try:
        surface = PolynomialGripSurface(
            pressure_ref=p_ref,
            speed_ref=v_ref,
            coefficients=coefficients,
            pressure_range=(float(p.min()), float(p.max())),
            speed_range=(float(v.min()), float(v.max())),
        )
    except ValueError as exc:
        raise ConfigError(f"the fitted surface is not usable: {exc}") from None
    fitted = a @ coef
    residuals = m - fitted
    ss_res = float(np.sum(residuals**2))
    ss_tot = float(np.sum((m - m.mean()) ** 2))
    return TireFit(
        surface=surface,
        mu=mu0,
        load_ref=load_ref,
        load_sensitivity=float(c[6]) if load is not None else None,
        r_squared=1.0 - ss_res / ss_tot if ss_tot > 0.0 else 1.0,
        rms=float(np.sqrt(ss_res / n)),
        max_residual=float(np.max(np.abs(residuals))),
        points=n,
        residuals=residuals,
    )
