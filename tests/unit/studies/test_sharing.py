"""Gear schedules shared between the cars a study compares (lapsim.studies.schedules,
lapsim.studies.sharing): a car's own schedule gives back its own lap, a schedule it cannot
drive is refused, the rounds end with the more capable of two neighbours never the slower
(a property on made-up lap times, then on real laps in a sensitivity table and a sweep)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap
from lapsim.studies import sharing
from lapsim.studies.parameters import IMPROVEMENTS, parameter, with_value
from lapsim.studies.schedules import (
    BASELINE,
    OWN,
    Drive,
    Schedule,
    course,
    decode,
    drive,
    encode,
    fastest,
)
from lapsim.studies.sensitivity import parse_steps, sensitivity
from lapsim.studies.sweep import Axis, run_sweep
from tests.unit.studies.conftest import mincurv_line

NOISE = 1e-3  # [s] the lap simulation's rounding on a fixed schedule (test_monotone_fixed_...)
PAIRS = [("oval", "subaru-wrx-sti-2010"), ("fsg", "fsae"), ("small_track", "formula")]


@pytest.mark.parametrize(("track", "car"), PAIRS)
def test_a_car_on_its_own_recorded_schedule_laps_its_own_lap_exactly(track, car):
    line, vehicle = mincurv_line(track, car), load_vehicle(car)
    lap = simulate_lap(line.path, vehicle)
    d = drive(line.path, vehicle, np.asarray(lap.gear, dtype=np.int8))
    assert d == Drive(lap.lap_time, float(lap.speed.max()), float(lap.speed.min()), d.gear_changes)
    assert d.gear_changes == int(np.count_nonzero(np.diff(lap.gear)))
    laps = course(load_track(track), vehicle, line)
    own, schedule = laps.own(vehicle, BASELINE)
    assert own.lap_time == lap.lap_time and laps.on(vehicle, schedule) == d


def test_a_schedule_with_a_gear_the_car_does_not_have_is_refused():
    line, car = mincurv_line("fsg", "fsae"), load_vehicle("fsae")
    lap = simulate_lap(line.path, car)
    n_gears = len(car.transmission.gear_ratios)
    more = np.minimum(np.asarray(lap.gear) + 1, n_gears + 1).astype(np.int8)
    assert more.max() == n_gears + 1  # a gear beyond its top gear somewhere
    assert drive(line.path, car, more) is None
    laps = course(load_track("fsg"), car, line)
    shared, _ = fastest(laps, car, [Schedule(more, "a car with more gears", lap_time=0.0)])
    assert shared.schedule == OWN and shared.refused == 1 and shared.laps == 2


def test_a_down_shift_that_takes_the_engine_past_its_rev_limit_is_refused():
    """A schedule from a car with a higher rev limit can ask for a gear too low for this
    car's engine at that speed: no driver engages it, and the lap simulation, which holds
    the engine at its limit, would slow the car to that gear's rev-limit speed at once."""
    line, car = mincurv_line("oval", "subaru-wrx-sti-2010"), load_vehicle("subaru-wrx-sti-2010")
    lap = simulate_lap(line.path, car)
    fast = int(np.argmax(lap.speed))
    assert lap.gear[fast] > 1
    low = np.array(lap.gear, dtype=np.int8)
    low[fast - 40 : fast + 1] = 1  # first gear on the way to the fastest point
    over = simulate_lap(line.path, car, gears=low)
    assert over.engine_speed.max() > 1.2 * car.engine.rev_limit  # what the refusal is for
    assert over.accel_long.min() < 4.0 * lap.accel_long.min()  # "braked" by the rev limit
    assert drive(line.path, car, low) is None


def test_a_lower_rev_limit_s_schedule_is_driven_by_the_car_with_the_higher_one():
    """The other way round: the car with the higher rev limit shifts up where the other had
    to; its engine never comes near its own limit, so the lap is one it can drive."""
    line, car = (
        mincurv_line("small_track", "subaru-wrx-sti-2010"),
        load_vehicle("subaru-wrx-sti-2010"),
    )
    rev = parameter("engine.rev_limit")
    lower = with_value(car, rev, car.engine.rev_limit - 800 * math.pi / 30)
    lap = simulate_lap(line.path, lower)
    d = drive(line.path, car, np.asarray(lap.gear, dtype=np.int8))
    assert d is not None and d.lap_time <= lap.lap_time + NOISE  # more capable: not slower


def test_encoded_schedules_decode_to_themselves():
    gears = np.array([2, 2, 3, 3, 3, 4, 3, 3, 2, 2, 2], dtype=np.int8)
    runs = encode(gears)
    assert runs == [[0, 2], [2, 3], [5, 4], [6, 3], [8, 2]]
    assert np.array_equal(decode(runs, len(gears)), gears) and encode(np.array([])) == []


def test_grid_and_nearest_neighbours():
    assert sharing.grid_neighbours([3]) == [[1], [0, 2], [1]]
    grid = sharing.grid_neighbours([2, 3])  # C order: point = 3 * i + j
    assert sorted(grid[4]) == [1, 3, 5] and sorted(grid[0]) == [1, 3]
    near = sharing.nearest_neighbours(np.array([[0.0, 0.0], [0.1, 0.0], [1.0, 1.0]]), 1)
    assert near == [[1], [0], [1]]


class _TableLaps:
    """Made-up laps: car ``i`` on the own schedule of car ``s`` takes ``times[i][s]``."""

    def __init__(self, times):
        self.times = times

    def on(self, car: int, schedule: Schedule, packed=None) -> Drive | None:
        t = self.times[car][int(schedule.origin)]
        return None if t is None else Drive(t, 0.0, 0.0, 0)


def _run(laps: _TableLaps, neighbours, mode: str) -> sharing.Sharing:
    n = len(laps.times)
    schedules = [Schedule(np.full(3, k, dtype=np.int8), str(k)) for k in range(n)]
    state = sharing.Sharing(
        schedules, [Drive(laps.times[k][k], 0.0, 0.0, 0) for k in range(n)], neighbours, mode=mode
    )
    while state.pending:
        done = state.next_round()
        found = [
            sharing.try_origins(laps, w.node, w, schedules, state.best(w.node)) for w in done.work
        ]
        state.apply(done, found)
    return state


@settings(max_examples=200, deadline=None)
@given(
    st.integers(2, 7).flatmap(
        lambda n: st.tuples(
            st.lists(st.floats(1.0, 2.0), min_size=n, max_size=n),  # each schedule's quality
            st.lists(st.floats(0.0, 0.2), min_size=n, max_size=n),  # capability steps
            st.lists(st.floats(0.0, 0.5), min_size=n * n, max_size=n * n),  # noise per pair
        )
    ),
    st.sampled_from(sharing.MODES),
)
def test_the_more_capable_of_two_neighbours_is_never_the_slower(data, mode):
    """Cars 0..n-1 in a row, each more capable than the one before: on any schedule it laps
    no slower (the fixed-schedule property). Their own schedules are of any quality. After
    the rounds, along the row every car is at least as fast as the one before it."""
    quality, steps, noise = data
    n = len(quality)
    capability = np.cumsum(steps)
    # on schedule s car i laps quality[s] + a part of the schedule that fits car s better
    # than others (never helping car i beyond its capability) - capability[i]
    times = [
        [quality[s] + noise[i * n + s] * (i != s) - capability[i] for s in range(n)]
        for i in range(n)
    ]
    for s in range(n):  # make the table monotone in capability on every schedule
        for i in range(1, n):
            times[i][s] = min(times[i][s], times[i - 1][s])
    state = _run(_TableLaps(times), [[k + 1] for k in range(n - 1)] + [[]], mode)
    best = [state.best(k) for k in range(n)]
    for k in range(n - 1):
        assert best[k + 1] <= best[k] + 1e-12
    for k in range(n):
        assert best[k] == times[k][state.winners[k]] <= times[k][k]


def test_a_schedule_a_car_cannot_drive_is_counted_not_taken():
    times = [[2.0, 1.0], [None, 1.5]]  # car 1 cannot drive car 0's schedule
    state = _run(_TableLaps(times), [[1], []], "all")
    assert state.winners == [1, 1] and state.refused == 1


#: Pairs whose laps change gear (the STI keeps one gear on the oval and on small_track).
SHIFTING = [("Norisring", "subaru-wrx-sti-2010"), ("fsg", "fsae")]


@pytest.fixture(scope="module", params=SHIFTING, ids=lambda p: f"{p[0]}-{p[1]}")
def shared_table(request):
    track, car = request.param
    return improvements_table(track, car, mincurv_line(track, car))


def improvements_table(track: str, car: str, line):
    """The sensitivity table of every improvement that changes the car (a relative step of
    a zero value, the shift time of a car with one gear, changes nothing)."""
    vehicle = load_vehicle(car)
    steps = [
        f"{p}={s}"
        for p, s in IMPROVEMENTS
        if not (parameter(p).parse_step(s).relative and parameter(p).value(vehicle) == 0.0)
    ]
    return sensitivity(load_track(track), vehicle, parse_steps(steps), line=line, skip_invalid=True)


def test_in_a_sensitivity_table_no_improvement_is_slower(shared_table):
    result = shared_table
    assert result.lap_time <= result.own_schedule_lap_time
    checked = 0
    for row in result.rows:
        if math.isnan(row.sensitivity):
            continue  # a rev limit past the end of a torque table: no car to compare
        assert row.lap_time_plus <= result.lap_time + NOISE, row
        assert result.lap_time <= row.lap_time_minus + NOISE, row
        checked += 1
    assert checked >= len(IMPROVEMENTS) - 1
    names = {BASELINE} | {f"{e['param']} {e['value']}" for e in result.evaluations[1:]}
    for e in result.evaluations:
        assert e["lap_time_s"] <= e["own_schedule_lap_time_s"]
        assert e["schedule"] == OWN or e["schedule"] in names


def _axis(path: str, step_text: str, car, each_way: int = 2) -> Axis:
    p = parameter(path)
    step = p.parse_step(step_text)
    lo, hi = sorted(step.new_value(p.value(car), s) for s in (-each_way, each_way))
    return Axis(p, lo, hi, (hi - lo) / (2 * each_way), f"{path} {step_text}")


@pytest.mark.parametrize(("path", "step"), [("engine.rev_limit", "+100rpm"), ("mass", "-1%")])
def test_in_a_sweep_no_improvement_is_slower_than_its_neighbour(path, step):
    track, car = load_track("Norisring"), load_vehicle("subaru-wrx-sti-2010")
    axis = _axis(path, step, car)
    points = [[v] for v in axis.values]
    line = mincurv_line("Norisring", "subaru-wrx-sti-2010")
    result = run_sweep(track, car, [axis], points, line=line, workers=2)
    times = [r["lap_time_s"] for r in result.rows]
    better = (lambda a, b: b) if parameter(path).parse_step(step).amount > 0 else (lambda a, b: a)
    worse = (lambda a, b: a) if better(0, 1) == 1 else (lambda a, b: b)
    for a, b in itertools.pairwise(times):
        assert better(a, b) <= worse(a, b) + NOISE
    assert result.sharing["complete"] and result.sharing["laps_per_point"] >= 1.0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("track", "car", "line"),
    [
        ("Monza", "subaru-wrx-sti-2010", "mincurv"),
        ("Monza", "subaru-wrx-sti-2010", "centerline"),
        ("Norisring", "subaru-wrx-sti-2010", "centerline"),
        ("Spielberg", "subaru-wrx-sti-2010", "mincurv"),
        ("fsg", "fsae", "centerline"),
    ],
)
def test_no_improvement_is_slower_on_the_circuits_of_the_issue(track, car, line):
    result = improvements_table(track, car, line)
    for row in result.rows:
        if not math.isnan(row.sensitivity):
            assert row.lap_time_plus <= result.lap_time + NOISE, row
            assert result.lap_time <= row.lap_time_minus + NOISE, row


def test_a_car_too_wide_for_the_track_is_refused_on_the_study_line_too():
    from lapsim.errors import TrackError

    track, car = load_track("small_track"), load_vehicle("fsae")
    wide = load_vehicle("fsae", overrides=["chassis.width=3.5m"])
    laps = course(track, car, "centerline")
    with pytest.raises(TrackError) as caught:
        laps.own(wide, "wide")
    with pytest.raises(TrackError) as direct:
        simulate_lap(track, wide)
    assert str(caught.value) == str(direct.value)
