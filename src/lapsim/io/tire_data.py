"""Reading tyre measurements for ``lapsim fit-tire``: a CSV with a header.

Columns: ``pressure_psi`` or ``pressure_kpa``, ``speed_mps`` or ``speed_kph``,
``friction_coeff``, and optionally ``load_n``; others are ignored. Every value is a plain
finite number; a bad one is an error naming the file, the row, the column and the value.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass

import numpy as np

from lapsim.errors import ConfigError
from lapsim.io.text import (
    MAX_TABLE_BYTES,
    check_row_count,
    number_hint,
    parse_number,
    read_text_file,
)
from lapsim.units import unit_factor

#: Unit factors to SI of the columns that may be given.
PRESSURE_COLUMNS = {"pressure_psi": unit_factor("psi", "Pa"), "pressure_kpa": 1e3}
SPEED_COLUMNS = {"speed_mps": 1.0, "speed_kph": 1.0 / 3.6}


@dataclass(frozen=True)
class TireData:
    """Measurements in SI: pressure [Pa], speed [m/s], friction coefficient [-], load [N]."""

    name: str
    pressure: np.ndarray
    speed: np.ndarray
    mu: np.ndarray
    load: np.ndarray | None


def read_tire_data(path: str | os.PathLike[str]) -> TireData:
    """The measurements of a tyre CSV (see the module's text)."""
    name, text = read_text_file(
        path, max_bytes=MAX_TABLE_BYTES, kind="tyre data file", error=ConfigError
    )
    check_row_count(text, name, error=ConfigError)
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and any(cell.strip() for cell in r)]
    if not rows:
        raise ConfigError(f"{name}: empty; expected a header and one row per measurement")
    header = [h.strip().lower() for h in rows[0]]

    def one_of(options: dict[str, float], what: str) -> tuple[int, float]:
        found = [h for h in options if h in header]
        if len(found) != 1:
            given = "both " + " and ".join(found) if found else "neither"
            raise ConfigError(
                f"{name}: header has {given} of {', '.join(options)}; expected one ({what})"
            )
        return header.index(found[0]), options[found[0]]

    cols = {
        "pressure": one_of(PRESSURE_COLUMNS, "the tyre pressure"),
        "speed": one_of(SPEED_COLUMNS, "the road speed"),
    }
    if "friction_coeff" not in header:
        raise ConfigError(
            f"{name}: header has no friction_coeff column; the columns are {', '.join(header)}"
        )
    cols["mu"] = (header.index("friction_coeff"), 1.0)
    if "load_n" in header:
        cols["load"] = (header.index("load_n"), 1.0)
    data: dict[str, list[float]] = {k: [] for k in cols}
    for line, row in enumerate(rows[1:], start=2):
        for key, (k, factor) in cols.items():
            cell = row[k] if k < len(row) else ""
            value = parse_number(cell)
            if value is None:
                raise ConfigError(
                    f"{name}: row {line}, column {header[k]}: {cell.strip()!r} is not a "
                    f"number{number_hint(cell)}"
                )
            if (key in ("pressure", "mu", "load") and value <= 0.0) or value < 0.0:
                raise ConfigError(
                    f"{name}: row {line}, column {header[k]}: {value:g} must be "
                    + (">= 0" if key == "speed" else "> 0")
                )
            data[key].append(value * factor)
    if not data["mu"]:
        raise ConfigError(f"{name}: no measurements below the header")
    return TireData(
        name=name,
        pressure=np.array(data["pressure"]),
        speed=np.array(data["speed"]),
        mu=np.array(data["mu"]),
        load=np.array(data["load"]) if "load" in data else None,
    )


#: The first line of a file ``lapsim fit-tire`` writes (it replaces only such files).
FIT_HEADER = "# Fitted by lapsim fit-tire"


def tire_toml(fit, source: str) -> str:
    """The ``[tire]`` section of a car file from a :class:`lapsim.vehicle.tire_fit.TireFit`:
    the fitted friction and load sensitivity, and ``[tire.grip_surface]``."""
    psi = PRESSURE_COLUMNS["pressure_psi"]
    s = fit.surface

    def p(value: float) -> str:
        return f'"{value / psi:.10g} psi"'

    def v(value: float) -> str:
        return f'"{value:.10g} m/s"'

    rows = ", ".join("[" + ", ".join(f"{c:.6g}" for c in row) + "]" for row in s.coefficients)
    lines = [
        f"{FIT_HEADER} from {source}: {fit.points} measurements, R^2 = {fit.r_squared:.4f}, "
        f"RMS = {fit.rms:.4g} (largest residual {fit.max_residual:.4g}).",
        "# Merge into the [tire] of a car file: radius, rolling resistance and the rest stay",
        "# the car's. A pressure outside pressure_range is refused when simulating; speeds",
        "# outside speed_range are taken at its ends.",
        "[tire]",
        f"mu_lat = {fit.mu:.6g}            # at the reference pressure, speed and load",
        f"mu_long = {fit.mu:.6g}           # the same: the data do not tell the directions apart",
        f"pressure = {p(s.pressure_ref)}   # the reference; set the pressure of the run here",
    ]
    if fit.load_ref is not None:
        lines += [
            f'load_ref = "{fit.load_ref:.5g} N"',
            f"load_sensitivity = {fit.load_sensitivity:.6g}",
        ]
    lines += [
        "",
        "[tire.grip_surface]",
        "# f = sum c[i][j] x^i y^j, x = (p - pressure_ref) / pressure_ref,",
        "# y = (v - speed_ref) / speed_ref",
        'kind = "polynomial"',
        f"pressure_ref = {p(s.pressure_ref)}",
        f"speed_ref = {v(s.speed_ref)}",
        f"coefficients = [{rows}]",
        f"pressure_range = [{p(s.pressure_range[0])}, {p(s.pressure_range[1])}]",
        f"speed_range = [{v(s.speed_range[0])}, {v(s.speed_range[1])}]",
        "",
    ]
    return "\n".join(lines)
