"""The limit envelope (lapsim.vehicle.envelope) against the exact limits it tabulates.

The envelope is read by the lap simulation at every point; the exact model
(lapsim.vehicle.limits) solves each limit to ~1e-11. The tables must reproduce it: the speed
bound to ~1e-6 where the grip factor is smooth in speed, the brake and drive forces to a
small share of the weight away from the very edge of the friction ellipse (where the exact
brake limit itself jumps: with the rolling resistance in the tyre's longitudinal force, an
axle within ~1e-4 of its lateral limit has no brake force left at zero brake force), and a
lap to ~1e-5 of one on much finer tables.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate import kernel
from lapsim.simulate.lap import kernel_arrays
from lapsim.vehicle import envelope, limits
from lapsim.vehicle.params import pack_vehicle
from lapsim.vehicle.table import speed_grip

CARS = ("subaru-wrx-sti-2010", "fsae", "formula", "tum-research-car")


@pytest.fixture(scope="module", params=CARS)
def packed_car(request):
    return pack_vehicle(load_vehicle(request.param))


def test_the_bound_table_is_the_exact_bound(packed_car):
    p, tab = packed_car
    kappa = np.geomspace(1e-4, 0.9, 3000)
    table = np.array([envelope.bound_at(p, tab, k) for k in kappa])
    exact = np.array([limits.speed_bound_at(p, tab, k, -1.0) for k in kappa])
    error = np.abs(table - exact) / exact
    # the STI's grip factor is sampled every 0.5 m/s, so its bound has a kink at every such
    # speed: a few points near them are off by up to 2e-5
    assert np.median(error) < 1e-8
    assert np.quantile(error, 0.99) < 1e-6
    assert error.max() < 3e-5
    # the top speed where the car corners at it, and above the table the exact solve
    assert envelope.bound_at(p, tab, 0.5 * p.layout.bound_kappa_cap) == p.speed_cap
    assert envelope.bound_at(p, tab, 2.0) == pytest.approx(
        limits.speed_bound_at(p, tab, 2.0, -1.0), rel=1e-12
    )


def test_the_bound_slope_is_the_derivative_of_the_bound(packed_car):
    p, tab = packed_car
    for kappa in (0.004, 0.02, 0.1, -0.05):
        h = 1e-7 * abs(kappa)
        fd = envelope.bound_at(p, tab, abs(kappa + h)) - envelope.bound_at(p, tab, abs(kappa - h))
        if envelope.bound_at(p, tab, abs(kappa)) >= p.speed_cap:
            continue
        assert envelope.bound_slope_at(p, tab, kappa) == pytest.approx(fd / (2 * h), rel=1e-5)


def _forces(p, tab, speed, share):
    """Exact and tabulated (brake, drive, resistance) at ``share`` of the lateral limit."""
    a = limits.accel_lat_limit(p, tab, speed, -1.0)
    ay = share * a
    gfac = speed_grip(p, tab, speed)
    res = limits.cornering_resistance(p, tab, speed, ay, gfac)
    exact = (
        limits.brake_capacity(p, speed, ay, gfac, res),
        limits.traction_capacity(p, speed, ay, gfac, res),
        res,
    )
    cell = envelope.envelope_cell(p, tab, speed, ay)
    table = (
        envelope.brake_force_in(p, tab, cell),
        envelope.drive_force_in(p, tab, cell),
        envelope.resistance_in(p, tab, speed, cell),
    )
    return exact, table


def test_the_force_tables_are_the_exact_limits(packed_car):
    p, tab = packed_car
    weight = p.mass * p.gravity
    errors = []
    for speed in np.linspace(0.3, 0.98 * p.speed_cap, 23):
        for share in np.linspace(0.0, 0.99, 23):
            exact, table = _forces(p, tab, speed, share)
            errors.append([abs(t - e) / weight for t, e in zip(table, exact, strict=True)])
    errors = np.array(errors)
    assert np.median(errors, axis=0).max() < 3e-5
    assert errors.max() < 5e-3  # at worst half a percent of the weight, next to the edge
    # exact at the nodes on a straight
    speed = 10.0 * p.layout.env_step
    exact, table = _forces(p, tab, speed, 0.0)
    assert table == pytest.approx(exact, rel=1e-8)


def test_on_a_straight_the_brake_force_is_capped_by_the_brake_system():
    # the tables hold the tyres' limit; the brake system's cap comes on reading
    car = pack_vehicle(load_vehicle("formula"))
    p, tab = car
    speed = 0.9 * p.speed_cap  # much downforce: the tyres could take more than the brakes give
    cell = envelope.envelope_cell(p, tab, speed, 0.0)
    assert envelope.brake_force_in(p, tab, cell) == p.brake_force


@pytest.mark.parametrize("track_name", ["fsg", "Norisring"])
def test_a_lap_on_the_default_tables_is_a_lap_on_much_finer_ones(track_name, monkeypatch):
    track = load_track(track_name)
    curvature, seg = kernel_arrays(track.centerline)

    def lap_time(car) -> float:
        out = kernel.simulate(car, curvature, seg, track.closed, kernel.NO_SCHEDULE)
        return float(out.trace["dt"].sum())

    for name in ("subaru-wrx-sti-2010", "fsae"):
        vehicle = load_vehicle(name)
        default = lap_time(pack_vehicle(vehicle))
        monkeypatch.setattr(envelope, "BOUND_NODES", 1024)
        monkeypatch.setattr(envelope, "ENV_ELLIPSE_NODES", 129)
        monkeypatch.setattr(envelope, "ENV_SPEED_STEP", 0.25)
        fine = lap_time(pack_vehicle(vehicle))
        monkeypatch.undo()
        assert default == pytest.approx(fine, rel=3e-5), name
        assert math.isfinite(default)
