"""Design sweeps (lapsim.studies.sweep): the points planned, each lap the car's own, failed
points kept as rows, parallel runs equal to serial ones, and clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from lapsim.errors import ConfigError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.parameters import parameter, with_value
from lapsim.studies.sweep import parse_axis, plan, run_sweep

PSI = 6894.757293168


@pytest.fixture(scope="module")
def small():
    return load_track("small_track"), load_vehicle("subaru-wrx-sti-2010")


def test_an_axis_takes_units_and_gives_its_values():
    axis = parse_axis("tire.pressure=17psi:35psi:1psi")
    assert axis.column == "tire.pressure_psi"
    assert axis.values.size == 19
    assert axis.values[0] == pytest.approx(17 * PSI) and axis.values[-1] == pytest.approx(35 * PSI)
    assert axis.shown(axis.values[3]) == pytest.approx(20.0)
    scale = parse_axis("engine.power=0.9:1.1:0.05")
    assert scale.column == "engine.power_x" and scale.values.size == 5
    assert parse_axis("engine.rev_limit=6000rpm:7000rpm:250rpm").values.size == 5


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("tire.pressure=17psi:35psi", "expected PATH=START:STOP:STEP"),
        ("tire.pressure=35psi:17psi:1psi", "STOP must be above START"),
        ("tire.pressure=17psi:35psi:-1psi", "STEP must be above 0"),
        ("tire.pressure=17psi:35psi:1e-9psi", "more than the 10000 of one axis"),
        ("tire.pressure=17kg:35psi:1psi", "tire.pressure"),
        ("tire.wobble=1:2:1", "has no field 'wobble'"),
    ],
)
def test_bad_axes_are_errors_that_say_what_was_expected(item, message):
    with pytest.raises(ConfigError, match="--param") as info:
        parse_axis(item)
    assert message in str(info.value)


def test_the_plan_is_a_grid_or_a_seeded_hypercube():
    p = parse_axis("tire.pressure=20psi:30psi:5psi")
    m = parse_axis("mass=1400kg:1500kg:50kg")
    r = parse_axis("engine.rev_limit=6000rpm:7000rpm:100rpm")
    assert len(plan([p])) == 3
    grid = plan([p, m])
    assert len(grid) == 9 and {tuple(x) for x in grid} == {
        (a, b) for a in p.values for b in m.values
    }
    with pytest.raises(ConfigError, match="for more, give --samples N"):
        plan([p, m, r])
    cube = plan([p, m, r], samples=20, seed=3)
    assert cube == plan([p, m, r], samples=20, seed=3) != plan([p, m, r], samples=20, seed=4)
    x = np.array(cube)
    # a Latin hypercube: each axis's range cut in 20, one point in each part
    for k, axis in enumerate((p, m, r)):
        bins = np.floor((x[:, k] - axis.start) / (axis.stop - axis.start) * 20).astype(int)
        assert sorted(bins.tolist()) == list(range(20))
    with pytest.raises(ConfigError, match="given twice"):
        plan([p, p])


def test_each_point_is_the_lap_of_the_car_so_changed(small):
    track, car = small
    axis = parse_axis("tire.pressure=20psi:34psi:7psi")
    points = plan([axis])
    result = run_sweep(track, car, [axis], points, workers=2, line="centerline")
    assert (
        result.status == "complete"
        and result.baseline_lap_time == simulate_lap(track, car).lap_time
    )
    assert result.line == "centerline" and result.line_headline == "on the centre line"
    param = parameter("tire.pressure")
    own = [simulate_lap(track, with_value(car, param, value)) for (value,) in points]
    for row, lap in zip(result.done, own, strict=True):
        assert row["status"] == "ok"
        assert row["own_schedule_lap_time_s"] == lap.lap_time
        # the fastest over its own schedule and its neighbours': that lap, exactly
        k = row["point"] - 1 if row["schedule"] == "own" else int(row["schedule"].split()[1]) - 1
        on = simulate_lap(
            track, lap_car(car, param, points[row["point"] - 1][0]), gears=own[k].gear
        )
        assert row["lap_time_s"] == on.lap_time <= lap.lap_time
        assert row["top_speed_mps"] == float(np.max(on.speed))
        assert row["gear_changes"] == int(np.count_nonzero(np.diff(on.gear)))
    assert result.best()["tire.pressure_psi"] == pytest.approx(34.0)
    (sens,) = result.sensitivities()
    assert sens["param"] == "tire.pressure" and sens["slope_s_per_unit"] < 0.0


def lap_car(car, param, value):
    return with_value(car, param, value)


def test_a_failed_point_is_a_row_and_the_others_run(small):
    track, car = small
    # 500 rpm is outside the field's range; 3750 rpm is below the turbo's spool speed (4000
    # rpm): neither is a car; 7000 rpm is the car's own
    axis = parse_axis("engine.rev_limit=500rpm:7000rpm:3250rpm")
    result = run_sweep(track, car, [axis], plan([axis]), workers=2)
    rows = result.done
    assert [r["status"] for r in rows] == ["failed", "failed", "ok"]
    assert rows[0]["message"].startswith("engine.rev_limit = 500 rpm makes an invalid car")
    assert "engine.turbo.spool_speed = 4000 rpm must be above idle_speed" in rows[1]["message"]
    assert np.isnan(rows[0]["lap_time_s"]) and result.failed == rows[:2]
    assert rows[2]["lap_time_s"] == result.baseline_lap_time


def test_threads_give_the_serial_results(small):
    track, car = small
    axes = [parse_axis("tire.pressure=20psi:34psi:7psi"), parse_axis("mass=1500kg:1600kg:100kg")]
    points = plan(axes)
    serial = run_sweep(track, car, axes, points, workers=1).table()
    parallel = run_sweep(track, car, axes, points, workers=4).table()
    assert serial == parallel


def test_a_stopped_sweep_keeps_the_points_it_ran(small):
    track, car = small
    axis = parse_axis("tire.pressure=17psi:35psi:1psi")
    result = run_sweep(track, car, [axis], plan([axis]), workers=1, stop=lambda: True)
    assert result.status == "interrupted"
    assert 0 < len(result.done) < 19
    assert all(r["status"] == "ok" for r in result.done)


def test_a_grid_value_is_exactly_the_value_its_number_gives():
    # 3500 + 5 x 500 rpm summed in rad/s is an ulp below 6000 rpm, which the STI refuses
    # (its peak power is at 6000 rpm, at most the rev limit)
    from lapsim.units import to_si

    axis = parse_axis("engine.rev_limit=3500rpm:7000rpm:500rpm")
    expected = [to_si(f"{rpm} rpm", "rad/s", where="") for rpm in range(3500, 7001, 500)]
    assert axis.values.tolist() == expected
    track = load_track("small_track")
    car = load_vehicle("subaru-wrx-sti-2010")
    (row,) = run_sweep(track, car, [axis], plan([axis])[5:6], workers=1).done  # 6000 rpm
    assert row["status"] == "ok", row["message"]


def test_with_a_line_for_each_point_a_schedule_is_shared_with_its_line():
    track, car = load_track("fsg"), load_vehicle("fsae")
    axis = parse_axis("mass=270kg:290kg:10kg")
    result = run_sweep(track, car, [axis], plan([axis]), reoptimize="mincurv", workers=2)
    assert result.status == "complete" and result.line == "re-optimized by mincurv"
    assert result.line_headline == "on lines re-optimized by mincurv for each car"
    for row in result.done:
        assert row["status"] == "ok" and len(row["lambda"]) == len(track.x)
        assert row["lap_time_s"] <= row["own_schedule_lap_time_s"]
    times = [r["lap_time_s"] for r in result.done]
    assert times == sorted(times)  # lighter is faster


def test_the_sharing_can_be_left_out():
    track, car = load_track("fsg"), load_vehicle("fsae")
    axis = parse_axis("mass=270kg:290kg:10kg")
    result = run_sweep(track, car, [axis], plan([axis]), line="centerline", schedules="own")
    assert result.sharing == {} and all(r["schedule"] == "own" for r in result.done)
    with pytest.raises(ConfigError, match="schedules 'best'"):
        run_sweep(track, car, [axis], plan([axis]), schedules="best")


def test_the_rounds_drive_each_point_kept_packed_car(small, monkeypatch):
    """Packing a car (its limit envelope) costs several laps: the rounds drive each point's
    kept packed car instead of packing it again in every round that drives it."""
    from lapsim.studies import schedules

    track, car = small
    given = []
    drive = schedules.drive

    def recorded(path, vehicle, gears, packed_car=None):
        given.append(packed_car)
        return drive(path, vehicle, gears, packed_car)

    monkeypatch.setattr(schedules, "drive", recorded)
    axes = [
        parse_axis("engine.rev_limit=6000rpm:7000rpm:250rpm"),
        parse_axis("mass=1500kg:1600kg:50kg"),
    ]
    result = run_sweep(track, car, axes, plan(axes), line="centerline", workers=2)
    assert result.sharing["laps"] == len(given) > 0  # points driven on other schedules
    assert all(pv is not None for pv in given)


def test_a_point_task_keeps_the_latest_packed_cars_and_pickles_without_them(small, monkeypatch):
    import pickle

    from lapsim.studies import sweep
    from lapsim.studies.schedules import course

    track, car = small
    monkeypatch.setattr(sweep, "PACKS_KEPT", 2)
    axes = (parse_axis("mass=1500kg:1600kg:50kg"),)
    task = sweep.PointTask(
        course(track, car, "centerline"), car, axes, tuple((v,) for v in axes[0].values)
    )
    first = task.packed(0)
    assert task.packed(0) is first and first.params.mass == pytest.approx(1500.0)
    task.packed(1)
    task.packed(0)  # the latest asked for: 1 is the one dropped next
    task.packed(2)
    assert list(task.packs) == [0, 2] and task.packed(0) is first
    copy = pickle.loads(pickle.dumps(task))  # for Dask workers: no cars, no packs
    assert (
        copy.cars == {}
        and len(copy.packs) == 0
        and copy.packed(1).params.mass == pytest.approx(1550.0)
    )
