"""The study engine (lapsim.studies.engine) on local threads: results in index order, skipped
indices, progress and results as they arrive, a stop request, a task's own error; and the
studies' tasks pickle (cloudpickle, as Dask sends them) and run the same after."""

from __future__ import annotations

import threading

import cloudpickle
import pytest

from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.studies import engine
from lapsim.studies.schedules import course
from lapsim.studies.sweep import PointTask, parse_axis, plan


def test_results_come_in_index_order_with_progress_and_each_result_once():
    seen: list[tuple[int, int]] = []
    ticks: list[tuple[int, int]] = []
    results, status = engine.run_tasks(
        lambda i: i * 10,
        9,
        workers=3,
        skip={0, 4},
        progress=lambda done, total: ticks.append((done, total)),
        on_result=lambda i, r: seen.append((i, r)),
    )
    assert status == "complete"
    assert results == [None, 10, 20, 30, None, 50, 60, 70, 80]
    assert sorted(seen) == [(i, 10 * i) for i in (1, 2, 3, 5, 6, 7, 8)]
    assert ticks[0] == (2, 9) and ticks[-1] == (9, 9)  # the skipped ones count as done
    assert [d for d, _ in ticks] == sorted(d for d, _ in ticks)


def test_a_stop_lets_running_tasks_end_and_starts_no_more():
    started: list[int] = []
    lock = threading.Lock()

    def task(i: int) -> int:
        with lock:
            started.append(i)
        return i

    results, status = engine.run_tasks(task, 100, workers=2, stop=lambda: True)
    assert status == "interrupted"
    ran = [r for r in results if r is not None]
    assert 0 < len(ran) <= 2 * engine.IN_FLIGHT_PER_THREAD  # the first queue, no more
    assert sorted(started) == sorted(ran)


def test_a_task_that_raises_ends_the_run_with_its_error():
    def task(i: int) -> int:
        if i == 3:
            raise ValueError("bad point")
        return i

    with pytest.raises(ValueError, match="bad point"):
        engine.run_tasks(task, 50, workers=2)


def test_nothing_to_run_is_complete():
    assert engine.run_tasks(lambda i: i, 3, skip={0, 1, 2}) == ([None, None, None], "complete")
    assert engine.run_tasks(lambda i: i, 0) == ([], "complete")


def test_a_sweep_task_with_its_track_line_and_car_pickles_and_runs_the_same():
    from lapsim.studies.sharing import Work
    from lapsim.studies.sweep_rounds import ShareTask, _schedule

    axes = [parse_axis("tire.pressure=20psi:30psi:5psi"), parse_axis("mass=1500kg:1600kg:50kg")]
    car = load_vehicle("subaru-wrx-sti-2010")
    task = PointTask(
        course(load_track("small_track"), car),  # on the mincurv line
        car,
        tuple(axes),
        tuple(tuple(p) for p in plan(axes)),
    )
    copy = cloudpickle.loads(cloudpickle.dumps(task))
    rows = [task(i) for i in range(9)]
    assert [copy(i) for i in range(9)] == rows
    assert all(r["status"] == "ok" for r in rows)
    schedules = {k: _schedule(task, r) for k, r in enumerate(rows) if k != 4}
    work = (Work(4, (0, 1, 2, 3, 5, 6, 7, 8)),)
    share = ShareTask(task, work, schedules, (rows[4]["lap_time_s"],))
    assert cloudpickle.loads(cloudpickle.dumps(share))(0) == share(0)


def test_a_tire_pressure_search_task_pickles_and_runs_the_same():
    from lapsim.studies.schedules import against
    from lapsim.studies.tire_pressure import _GuessSearch, _PressureLaps

    car = load_vehicle("subaru-wrx-sti-2010")
    lo, hi = car.tire.grip_surface.pressure_range
    shared, _ = against(load_track("small_track"), car, "centerline")
    laps = _PressureLaps(shared, car, lo, hi)
    grid = tuple(lo + (hi - lo) * k / 4 for k in range(5))
    times = tuple(laps.timed(p).lap_time for p in grid)
    task = _GuessSearch(laps, (grid[2],), grid, times)
    copy = cloudpickle.loads(cloudpickle.dumps(task))
    assert copy(0) == task(0)


def test_an_unreachable_scheduler_names_the_address(monkeypatch):
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 0.3)
    with pytest.raises(engine.SchedulerUnreachable, match=r"--scheduler tcp://127\.0\.0\.1:9: "):
        engine.run_tasks(lambda i: i, 3, scheduler="tcp://127.0.0.1:9")
    with pytest.raises(engine.SchedulerUnreachable, match="--scheduler not an address::"):
        engine.run_tasks(lambda i: i, 3, scheduler="not an address::")
