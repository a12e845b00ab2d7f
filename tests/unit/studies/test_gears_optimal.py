"""The studies with ``gears="optimal"``: each car on its own least-time schedule and on the
schedules of the cars it is compared with, so a more capable car is never slower (issue 18:
not beyond 1 ms); the gears named in the results and the plot titles."""

from __future__ import annotations

import pytest

from lapsim.errors import ConfigError
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies.schedules import course
from lapsim.studies.sensitivity import parse_steps, sensitivity

#: The tolerance of issue 18 for "not slower" on the least-time schedules. [s]
SLOWER = 1e-3


def _table(track: str, car: str, steps: list[str]):
    return sensitivity(
        load_track(track), load_vehicle(car), parse_steps(steps), line="centerline", gears="optimal"
    )


@pytest.mark.parametrize(
    ("track", "car", "steps"),
    [
        ("fsg", "fsae", ["engine.power=+1%", "mass=-1%", "transmission.shift_time=-10%"]),
        ("small_track", "subaru-wrx-sti-2010", ["engine.rev_limit=+100rpm", "engine.power=+1%"]),
    ],
)
def test_a_more_capable_car_is_not_slower_on_the_least_time_schedules(track, car, steps):
    """Every step here makes the plus car more capable than the car as it is, and the car as
    it is more capable than the minus car."""
    result = _table(track, car, steps)
    assert result.gears == "optimal"
    base = simulate_lap(load_track(track), load_vehicle(car), gears="optimal")
    assert result.own_schedule_lap_time == pytest.approx(base.lap_time, abs=1e-9)
    assert result.lap_time <= result.own_schedule_lap_time
    for row in result.rows:
        assert row.lap_time_plus <= result.lap_time + SLOWER, row.param
        assert result.lap_time <= row.lap_time_minus + SLOWER, row.param
    for e in result.evaluations:
        assert e["lap_time_s"] <= e["own_schedule_lap_time_s"]


def test_the_tornado_title_names_the_line_and_the_gears():
    from lapsim.report import plots

    result = _table("fsg", "fsae", ["engine.power=+1%"])
    ax = plots.plot_tornado(result)
    try:
        assert "on the centre line (optimal gears)" in ax.get_title()
    finally:
        import matplotlib.pyplot as plt

        plt.close(ax.figure)


@pytest.mark.parametrize("gears", ["fastest", "heuristic", None])
def test_an_unknown_gears_name_is_an_error_naming_it(gears):
    with pytest.raises(ConfigError, match=f"gears must be one of driver, optimal, got {gears!r}"):
        course(load_track("fsg"), load_vehicle("fsae"), "centerline", gears=gears)
