"""The delivered torque's build-up: throttle lag and a turbocharger's boost (vehicle.response)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lapsim.errors import ConfigError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.parameters import editable
from lapsim.vehicle.config import Vehicle
from lapsim.vehicle.params import pack_vehicle
from lapsim.vehicle.response import boost_time_constant, lags, torque_build_up

RPM = math.pi / 30.0


def _without_turbo(car: Vehicle) -> Vehicle:
    data = editable(car)
    data["engine"]["turbo"] = None
    return Vehicle.model_validate(data)


def test_the_sti_preset_has_a_turbo_with_labelled_estimates():
    car = load_vehicle("subaru-wrx-sti-2010")
    turbo = car.engine.turbo
    assert turbo is not None
    assert turbo.spool_speed == pytest.approx(4000 * RPM)
    assert 0 < turbo.boost_share < 1
    assert turbo.time_constant_idle > turbo.time_constant > 0
    from importlib.resources import files

    text = (files("lapsim") / "data" / "vehicles" / "subaru-wrx-sti-2010.toml").read_text()
    block = text.split("[engine.turbo]")[1].split("\n[")[0]
    for key in ("spool_speed", "boost_share", "time_constant ", "time_constant_idle"):
        line = next(x for x in block.splitlines() if x.startswith(key))
        assert "estimate" in line, line


def test_boost_time_constant_by_hand():
    p = pack_vehicle(load_vehicle("subaru-wrx-sti-2010")).params
    idle, spool = 800 * RPM, 4000 * RPM
    assert boost_time_constant(p, idle) == pytest.approx(1.5)
    assert boost_time_constant(p, 0.5 * idle) == pytest.approx(1.5)
    assert boost_time_constant(p, spool) == pytest.approx(0.25)
    assert boost_time_constant(p, 6500 * RPM) == pytest.approx(0.25)
    # linear between idle and the spool speed: 2400 rpm is half way
    assert boost_time_constant(p, 2400 * RPM) == pytest.approx(0.25 + 0.5 * (1.5 - 0.25))


def test_torque_build_up_by_hand():
    p = pack_vehicle(load_vehicle("subaru-wrx-sti-2010")).params
    dt, b = 0.05, 0.42
    # above the spool speed: 0.1 s throttle lag, boost 0.1 + 0.25 s
    expected = 1 - (1 - b) * math.exp(-dt / 0.1) - b * math.exp(-dt / 0.35)
    assert torque_build_up(p, dt, 5000 * RPM) == pytest.approx(expected, rel=1e-12)
    # at idle the boost lags 0.1 + 1.5 s
    expected_idle = 1 - (1 - b) * math.exp(-dt / 0.1) - b * math.exp(-dt / 1.6)
    assert torque_build_up(p, dt, 800 * RPM) == pytest.approx(expected_idle, rel=1e-12)
    assert torque_build_up(p, dt, 800 * RPM) < torque_build_up(p, dt, 5000 * RPM)
    # without a turbo it is the throttle's first-order lag alone
    na = pack_vehicle(_without_turbo(load_vehicle("subaru-wrx-sti-2010"))).params
    assert torque_build_up(na, dt, 800 * RPM) == pytest.approx(1 - math.exp(-dt / 0.1))
    assert lags(na) and lags(p)
    instant = pack_vehicle(load_vehicle("fsae", ["engine.throttle_time_constant=0 s"])).params
    assert not lags(instant)
    assert torque_build_up(instant, dt, 500.0) == 1.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "engine.turbo.spool_speed=700rpm",
            "engine.turbo.spool_speed = 700 rpm must be above idle_speed (800 rpm) and at most "
            "rev_limit (7000 rpm)",
        ),
        (
            "engine.turbo.spool_speed=7200rpm",
            "engine.turbo.spool_speed = 7200 rpm must be above idle_speed",
        ),
        ("engine.turbo.time_constant_idle=0.1s", "must be at least time_constant (0.25 s)"),
        ("engine.turbo.boost_share=1.2", "engine.turbo.boost_share must be > 0 and < 1, got 1.2"),
    ],
)
def test_bad_turbo_values_are_one_line_errors(override, message):
    with pytest.raises(ConfigError) as err:
        load_vehicle("subaru-wrx-sti-2010", [override])
    text = str(err.value)
    assert message in text
    assert "\n" not in text.strip()


def test_boost_lag_costs_time_out_of_slow_corners():
    track = load_track("Monza")
    # the preset's driver keeps the engine above its 4000 rpm spool speed wherever the torque
    # builds up at Monza; a 6000 rpm spool speed puts the slow build-up on the lap
    late = "engine.turbo.spool_speed=6000rpm"
    car = load_vehicle("subaru-wrx-sti-2010", [late])
    spooled = load_vehicle("subaru-wrx-sti-2010", [late, "engine.turbo.time_constant_idle=0.25s"])
    lap, lap_spooled = simulate_lap(track, car), simulate_lap(track, spooled)
    lap_na = simulate_lap(track, _without_turbo(car))
    # the slow spool below the spool speed costs time; a boost lag at all costs more than none
    assert lap.lap_time > lap_spooled.lap_time > lap_na.lap_time
    # the delivered torque never rises faster than the build-up at the engine speed allows
    p = pack_vehicle(car).params
    torque, full = lap.engine_torque, np.asarray(car.engine.torque(lap.engine_speed))
    dt = np.diff(lap.time)
    checked = 0
    for i in range(1, len(torque) - 2):
        if lap.shift[i] != 0 or lap.shift[i + 1] != 0 or torque[i + 1] <= torque[i]:
            continue
        # the step's own time is its estimate: allow the larger of it and its neighbours'
        step = max(dt[i - 1], dt[i], dt[i + 1])
        share = torque_build_up(p, 1.5 * step, lap.engine_speed[i])
        assert torque[i + 1] - torque[i] <= (full[i + 1] - torque[i]) * share + 1e-6, i
        checked += 1
    assert checked > 100
