"""Fitting a tyre grip surface to measurements (lapsim.vehicle.tire_fit, lapsim.io.tire_data,
``lapsim fit-tire``): a known surface recovered, the file a car can use, clear errors."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from lapsim.errors import ConfigError
from lapsim.io.tire_data import read_tire_data, tire_toml
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.parameters import editable
from lapsim.vehicle.config import Vehicle
from lapsim.vehicle.tire_fit import fit_grip_surface
from tests.cli.test_cli import run_inprocess

PSI = 6894.757293168
# the surface the data come from, about the medians of the data (26 psi, 60 km/h, 4000 N)
TRUE = {"c01": 0.03, "c02": -0.01, "c10": 0.05, "c11": -0.2, "c20": -0.5, "mu": 1.1, "k": -0.1}


def _measurements(noise: float = 0.0, load: bool = True) -> str:
    rng = np.random.default_rng(7)
    rows = ["pressure_psi,speed_kph,friction_coeff" + (",load_n" if load else "")]
    for p in (17, 20, 23, 26, 29, 32, 35):
        for v in (10, 35, 60, 85, 110):
            for fz in (3000, 4000, 5000) if load else (4000,):
                x, y = (p - 26) / 26, (v - 60) / 60
                f = 1 + TRUE["c01"] * y + TRUE["c02"] * y * y + TRUE["c10"] * x
                f += TRUE["c11"] * x * y + TRUE["c20"] * x * x + TRUE["k"] * (fz / 4000 - 1)
                mu = TRUE["mu"] * f + rng.normal(0.0, noise)
                rows.append(f"{p},{v},{mu!r}" + (f",{fz}" if load else ""))
    return "\n".join(rows) + "\n"


def test_a_known_surface_is_recovered(tmp_path):
    path = tmp_path / "tyre.csv"
    path.write_text(_measurements())
    data = read_tire_data(path)
    assert data.pressure[0] == pytest.approx(17 * PSI) and data.speed[0] == pytest.approx(10 / 3.6)
    fit = fit_grip_surface(data.pressure, data.speed, data.mu, data.load)
    c = fit.surface.coefficients
    assert fit.mu == pytest.approx(TRUE["mu"], rel=1e-9)
    assert fit.load_sensitivity == pytest.approx(TRUE["k"], abs=1e-9)
    assert fit.load_ref == pytest.approx(4000.0)
    assert c[0] == pytest.approx([1.0, TRUE["c01"], TRUE["c02"]], abs=1e-9)
    assert c[1] == pytest.approx([TRUE["c10"], TRUE["c11"]], abs=1e-9)
    assert c[2] == pytest.approx([TRUE["c20"]], abs=1e-9)
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12) and fit.rms < 1e-12
    assert fit.surface.pressure_range == pytest.approx((17 * PSI, 35 * PSI))


def test_noise_shows_in_the_fit_quality(tmp_path):
    path = tmp_path / "tyre.csv"
    path.write_text(_measurements(noise=0.01, load=False))
    data = read_tire_data(path)
    fit = fit_grip_surface(data.pressure, data.speed, data.mu)
    assert fit.load_ref is None and fit.load_sensitivity is None
    assert 0.005 < fit.rms < 0.015  # the noise's standard deviation, 0.01
    assert 0.8 < fit.r_squared < 0.999
    assert fit.residuals.shape == (35,)


def test_the_written_section_makes_a_car_that_laps(tmp_path):
    path = tmp_path / "tyre.csv"
    path.write_text(_measurements())
    data = read_tire_data(path)
    fit = fit_grip_surface(data.pressure, data.speed, data.mu, data.load)
    section = tomllib.loads(tire_toml(fit, "tyre.csv"))["tire"]
    car = editable(load_vehicle("subaru-wrx-sti-2010"))
    car["tire"].update(section)
    vehicle = Vehicle.model_validate(car)
    assert vehicle.tire.pressure == pytest.approx(26 * PSI)
    assert vehicle.tire.grip_factor(60 / 3.6) == pytest.approx(1.0, abs=1e-9)
    assert vehicle.tire.load_sensitivity == pytest.approx(TRUE["k"], abs=1e-6)
    assert simulate_lap(load_track("small_track"), vehicle).lap_time > 0.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("speed_mps,friction_coeff\n1,1\n", "neither of pressure_psi, pressure_kpa"),
        ("pressure_psi,pressure_kpa,speed_mps,friction_coeff\n", "both pressure_psi and"),
        ("pressure_psi,speed_mps\n20,1\n", "no friction_coeff column"),
        ("pressure_psi,speed_mps,friction_coeff\n20,1,x\n", "row 2, column friction_coeff: 'x'"),
        ("pressure_psi,speed_mps,friction_coeff\n20,1,nan\n", "(it must be a finite number)"),
        ("pressure_psi,speed_mps,friction_coeff\n20,-1,1\n", "column speed_mps: -1 must be >= 0"),
        ("pressure_psi,speed_mps,friction_coeff\n0,1,1\n", "column pressure_psi: 0 must be > 0"),
        ("pressure_psi,speed_mps,friction_coeff\n", "no measurements below the header"),
    ],
)
def test_bad_files_are_errors_naming_the_row_and_column(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"bad\.csv: ") as info:
        read_tire_data(path)
    assert message in str(info.value)


def test_too_few_or_too_alike_measurements_are_errors():
    p = np.full(10, 30 * PSI)
    v = np.linspace(5.0, 40.0, 10)
    with pytest.raises(ConfigError, match="1 distinct pressures: a quadratic in each needs"):
        fit_grip_surface(p, v, np.ones(10))
    with pytest.raises(ConfigError, match="5 measurements: the surface needs at least 8"):
        fit_grip_surface(p[:5], v[:5], np.ones(5))


def test_fit_tire_command_writes_the_section_and_replaces_only_its_own(
    monkeypatch, capsys, tmp_path
):
    data = tmp_path / "tyre.csv"
    data.write_text(_measurements(noise=0.002))
    out = tmp_path / "tire.toml"
    code, stdout, err = run_inprocess(monkeypatch, capsys, "fit-tire", str(data), "--out", str(out))
    assert code == 0, err
    assert "R^2 = " in stdout and "RMS = " in stdout
    assert (tmp_path / "tire.png").stat().st_size > 0
    assert tomllib.loads(out.read_text())["tire"]["grip_surface"]["kind"] == "polynomial"
    # again: it replaces its own file
    code, _, err = run_inprocess(monkeypatch, capsys, "fit-tire", str(data), "--out", str(out))
    assert code == 0, err
    # a file it did not write is kept
    mine = tmp_path / "mine.toml"
    mine.write_text("[tire]\n")
    code, _, err = run_inprocess(monkeypatch, capsys, "fit-tire", str(data), "--out", str(mine))
    assert code != 0 and "was not written by lapsim fit-tire" in err
    assert mine.read_text() == "[tire]\n"
