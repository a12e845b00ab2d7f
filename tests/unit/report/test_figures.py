"""Figures drawn in worker processes (``lapsim.cli.figures``): the same files as drawn
in-process, failures raised in the command, a dead worker's figures drawn in-process, and what
cannot travel to a worker drawn in-process."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.image
import numpy as np
import pytest

from lapsim.cli import figures
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.simulate.lap import simulate_lap


@pytest.fixture(scope="module")
def lap_and_track():
    track = load_track("fsg")
    return simulate_lap(track, load_vehicle("fsae")), track


def pixels(path) -> np.ndarray:
    return matplotlib.image.imread(path)


def test_workers_draw_the_same_figures_as_this_process(lap_and_track, tmp_path):
    lap, track = lap_and_track
    with figures.WorkerFigures() as drawer:
        drawer.draw("plot_track_speed", tmp_path / "w_track.png", lap, track)
        drawer.draw("plot_speed", tmp_path / "w_speed.png", lap)
        drawer.wait()
        assert all(w.process.poll() is None for w in drawer._workers)  # still there for more
    with figures.Figures() as here:
        here.draw("plot_track_speed", tmp_path / "h_track.png", lap, track)
        here.draw("plot_speed", tmp_path / "h_speed.png", lap)
        here.wait()
    for name in ("track", "speed"):
        np.testing.assert_array_equal(
            pixels(tmp_path / f"w_{name}.png"), pixels(tmp_path / f"h_{name}.png")
        )
    assert all(w.process.poll() == 0 for w in drawer._workers)  # ended with the context


def test_a_failure_in_a_worker_is_raised_by_wait(lap_and_track, tmp_path):
    lap, _ = lap_and_track
    with figures.WorkerFigures() as drawer:
        drawer.draw("plot_speed", tmp_path / "speed", lap)  # no extension: no format
        drawer.draw("plot_speed", tmp_path / "speed.png", lap)
        with pytest.raises(ValueError, match="no file extension"):
            drawer.wait()
    assert (tmp_path / "speed.png").is_file()  # the other figure was still drawn
    assert not (tmp_path / "speed").exists()


def test_a_dead_workers_figures_are_drawn_here(lap_and_track, tmp_path):
    lap, _ = lap_and_track
    with figures.WorkerFigures() as drawer:
        for worker in drawer._workers:
            worker.process.kill()
            worker.process.wait()
        drawer.draw("plot_speed", tmp_path / "speed.png", lap)
        drawer.wait()
    assert pixels(tmp_path / "speed.png").shape[0] > 100


def test_what_cannot_travel_is_drawn_here(tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "draw", lambda *job: drawn.append(job))
    with figures.WorkerFigures() as drawer:
        drawer.draw("plot_speed", tmp_path / "speed.png", lambda: None)  # a lambda: no pickle
        drawer.wait()
    assert [job[0] for job in drawn] == ["plot_speed"]


def test_commands_draw_in_workers_only_when_lapsim_is_the_process(monkeypatch):
    with figures.started(False) as none:
        assert none is None
    monkeypatch.setattr(figures, "workers_allowed", False)
    with figures.started(True) as here:
        assert type(here) is figures.Figures
    monkeypatch.setattr(figures, "workers_allowed", True)
    with figures.started(True) as there:
        assert isinstance(there, figures.WorkerFigures)
