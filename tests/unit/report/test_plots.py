"""The plots of ``lapsim.report.plots`` on the Agg backend, on short simulated laps.

Each plot is saved as the command line saves it (:func:`save_figure`) and read back: a PNG of
the figure's size at 130 dpi, not blank; its axes carry the labels, titles and artists the
function draws, from the lap's own numbers; every figure is closed when it has been saved,
also when the save fails, so that no figure is left open across calls.
"""

from __future__ import annotations

import dataclasses
import struct

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection, PathCollection

import lapsim
from lapsim.report import plots
from lapsim.track.path import Path
from tests.conftest import point_mass_car

DPI = 130  # save_figure's
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
KMH = 3.6


@pytest.fixture(autouse=True)
def no_open_figures():
    """Each test starts with no open figure, and leaves none to the next (the tests check
    what save_figure closes themselves)."""
    plt.close("all")
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def fsg():
    track, car = lapsim.load_track("fsg"), lapsim.load_vehicle("fsae")
    return track, car, lapsim.simulate_lap(track, car)


@pytest.fixture(scope="module")
def acceleration():
    track = lapsim.load_track("acceleration")
    return track, lapsim.simulate_lap(track, lapsim.load_vehicle("fsae"))


@pytest.fixture(scope="module")
def centerline_result(fsg):
    track, car, _ = fsg
    return lapsim.optimize_line(track, car, "centerline")


def png_size(path) -> tuple[int, int]:
    """(width, height) of a PNG file from its header chunk; checks the signature."""
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE, f"{path.name} is not a PNG file"
    assert head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def saved(ax, path, size_in: tuple[float, float]) -> np.ndarray:
    """Save ``ax``'s figure with save_figure, check the file, return its pixels."""
    assert tuple(ax.figure.get_size_inches()) == size_in
    plots.save_figure(ax, path)
    assert plt.get_fignums() == [], "save_figure left the figure open"
    assert png_size(path) == (round(size_in[0] * DPI), round(size_in[1] * DPI))
    pixels = plt.imread(path)  # decodes the whole file
    assert pixels.shape[:2] == (round(size_in[1] * DPI), round(size_in[0] * DPI))
    assert np.ptp(pixels[..., :3]) > 0.5, "the image is blank"
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary file left
    return pixels


def title_of(lap) -> str:
    return f"{lap.track} - {lap.vehicle}: {lap.lap_time:.3f} s"


# --- gear_changes ------------------------------------------------------------------------------


def test_gear_changes_are_the_points_where_a_new_gear_is_engaged(fsg):
    *_, lap = fsg
    idx = plots.gear_changes(lap)
    assert idx.size > 5 and idx.dtype.kind == "i"
    assert np.all(lap.gear[idx] != lap.gear[idx - 1])
    rest = np.setdiff1d(np.arange(1, lap.n_points), idx)
    assert np.all(lap.gear[rest] == lap.gear[rest - 1])


# --- plot_track_speed --------------------------------------------------------------------------


def test_track_speed_on_a_closed_course(fsg, tmp_path):
    track, _, lap = fsg
    ax = plots.plot_track_speed(lap, track)
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.get_title() == title_of(lap)
    assert ax.get_aspect() == 1.0
    # the line: one coloured segment per point, the closing one included, coloured by speed
    line = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(line) == 1
    segments = line[0].get_segments()
    assert len(segments) == lap.n_points
    assert np.allclose(segments[-1], [[lap.x[-1], lap.y[-1]], [lap.x[0], lap.y[0]]])
    assert np.array_equal(line[0].get_array(), lap.speed * KMH)
    # the two boundaries, closed, and the start marker
    assert len(ax.lines) == 3
    left = ax.lines[0].get_xydata()
    assert len(left) == len(track.x) + 1
    assert np.allclose(left[:-1], track.left_boundary) and np.allclose(left[-1], left[0])
    assert np.allclose(ax.lines[1].get_xydata()[:-1], track.right_boundary)
    assert tuple(ax.lines[2].get_xydata()[0]) == (lap.x[0], lap.y[0])
    # the gear changes: a marker and the new gear's number at each
    idx = plots.gear_changes(lap)
    marks = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert len(marks) == 1 and np.allclose(marks[0].get_offsets(), np.c_[lap.x[idx], lap.y[idx]])
    assert [t.get_text() for t in ax.texts] == [str(g) for g in lap.gear[idx]]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["gear change"]
    # the colour bar
    colorbars = [a for a in ax.figure.axes if a is not ax]
    assert len(colorbars) == 1 and colorbars[0].get_ylabel() == "speed [km/h]"
    saved(ax, tmp_path / "track_speed.png", (8.0, 7.0))


def test_track_speed_on_an_open_course_without_the_track(acceleration, tmp_path):
    _, lap = acceleration
    ax = plots.plot_track_speed(lap)
    (line,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(line.get_segments()) == lap.n_points - 1  # no closing segment
    assert len(ax.lines) == 1  # the start marker only: no boundaries without the track
    saved(ax, tmp_path / "open.png", (8.0, 7.0))


def test_track_speed_without_gear_changes_has_no_legend(tmp_path):
    radius, n = 30.0, 360
    theta = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = Path.from_arrays(
        radius * np.cos(theta), radius * np.sin(theta), np.full(n, 1.0 / radius), closed=True
    )
    lap = lapsim.simulate_lap(ring, point_mass_car())
    assert plots.gear_changes(lap).size == 0
    ax = plots.plot_track_speed(lap)
    assert ax.get_legend() is None and len(ax.texts) == 0
    assert not [c for c in ax.collections if isinstance(c, PathCollection)]
    assert ax.get_title() == f"line - {lap.vehicle}: {lap.lap_time:.3f} s"  # a bare path
    saved(ax, tmp_path / "ring.png", (8.0, 7.0))


# --- plot_speed --------------------------------------------------------------------------------


def test_speed_against_distance_with_the_gear(fsg, tmp_path):
    *_, lap = fsg
    ax = plots.plot_speed(lap)
    assert ax.get_xlabel() == "distance [m]" and ax.get_ylabel() == "speed [km/h]"
    assert ax.get_title() == title_of(lap)
    bound, speed = ax.lines
    assert bound.get_label() == "vehicle-dynamics bound" and speed.get_label() == "speed"
    assert np.array_equal(speed.get_xdata(), lap.distance)
    assert np.allclose(speed.get_ydata(), lap.speed * KMH)
    # the bound is cut at 1.25 times the top speed (it is infinite on straights)
    cap = 1.25 * lap.speed.max()
    assert np.allclose(bound.get_ydata(), np.minimum(lap.speed_bound, cap) * KMH)
    assert ax.get_xlim() == (lap.distance[0], lap.distance[-1])
    assert ax.get_ylim() == pytest.approx((0.0, 1.3 * lap.speed.max() * KMH))
    gear_ax = ax.gear_axis
    assert gear_ax.get_ylabel() == "gear [-]" and len(gear_ax.lines) == 1
    assert np.array_equal(gear_ax.lines[0].get_ydata(), lap.gear)
    assert list(gear_ax.get_yticks()) == list(range(1, int(lap.gear.max()) + 1))
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["vehicle-dynamics bound", "speed", "gear"]
    saved(ax, tmp_path / "speed.png", (11.0, 4.5))


def test_plots_draw_into_a_given_axes(fsg):
    track, _, lap = fsg
    fig, (a, b) = plt.subplots(1, 2)
    assert plots.plot_speed(lap, ax=a) is a
    assert plots.plot_track_speed(lap, track, ax=b) is b
    assert plt.get_fignums() == [fig.number]  # no figure of their own
    assert len(a.lines) == 2 and len(b.lines) == 3
    plt.close(fig)


# --- plot_line and plot_convergence ------------------------------------------------------------


def test_line_over_the_track_with_its_gates(fsg, centerline_result, tmp_path):
    track, _, _ = fsg
    res = centerline_result
    ax = plots.plot_line(res, track)
    assert ax.get_title() == (
        f"{track.name} - {res.lap.vehicle}: centerline line, {res.lap_time:.3f} s"
    )
    n, k = len(track.x), max(1, len(track.x) // 150)
    line, _, gates = ax.collections
    assert len(line.get_segments()) == res.lap.n_points
    assert len(gates.get_segments()) == len(range(0, n, k))
    assert np.allclose(gates.get_segments()[1], [track.gate_left[k], track.gate_right[k]])
    every = plots.plot_line(res, track, gate_every=10).collections[-1]
    assert len(every.get_segments()) == len(range(0, n, 10))
    plt.close(every.figure)
    saved(ax, tmp_path / "track_line.png", (8.0, 7.0))


def test_convergence_of_an_optimization(centerline_result, tmp_path):
    history = np.array([24.0, 23.1, 22.7, 22.65])
    res = dataclasses.replace(centerline_result, history=history, status="converged")
    ax = plots.plot_convergence(res)
    assert ax.get_xlabel() == "iteration [-]" and ax.get_ylabel() == "lap time [s]"
    assert ax.get_title() == f"centerline: converged, {res.lap_time:.3f} s"
    (line,) = ax.lines
    assert np.array_equal(line.get_xdata(), np.arange(4))
    assert np.array_equal(line.get_ydata(), history)
    assert ax.get_xlim() == (0.0, 3.0)
    saved(ax, tmp_path / "convergence.png", (7.0, 4.0))


def test_convergence_without_a_history_says_so(centerline_result, tmp_path):
    assert centerline_result.history.size == 0
    ax = plots.plot_convergence(centerline_result)
    assert len(ax.lines) == 0
    assert [t.get_text() for t in ax.texts] == ["centerline: no iterations to show"]
    saved(ax, tmp_path / "convergence.png", (7.0, 4.0))


# --- save_figure: figures closed, bad paths ----------------------------------------------------


def test_no_figure_is_left_open_across_calls(fsg, centerline_result, tmp_path):
    track, _, lap = fsg
    for i in range(2):  # as a run writes its plots, twice over
        plots.save_figure(plots.plot_track_speed(lap, track), tmp_path / f"t{i}.png")
        plots.save_figure(plots.plot_speed(lap), tmp_path / f"s{i}.png")
        plots.save_figure(plots.plot_line(centerline_result, track), tmp_path / f"l{i}.png")
        plots.save_figure(plots.plot_convergence(centerline_result), tmp_path / f"c{i}.png")
        assert plt.get_fignums() == []
    assert len(list(tmp_path.iterdir())) == 8


def test_the_extension_chooses_the_format(fsg, tmp_path):
    *_, lap = fsg
    plots.save_figure(plots.plot_speed(lap), tmp_path / "speed.svg")
    assert (tmp_path / "speed.svg").read_text().lstrip().startswith("<?xml")
    plots.save_figure(plots.plot_speed(lap), tmp_path / "in.a.folder" / "speed.PNG")
    assert png_size(tmp_path / "in.a.folder" / "speed.PNG") == (1430, 585)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("speed.xyz", r"Format 'xyz' is not supported \(supported formats: .*png"),
        ("speed", r"speed: no file extension to tell the image format \(.png, .svg\)"),
        ("run.d/speed", r"run.d/speed: no file extension"),
    ],
)
def test_a_bad_file_name_is_a_clear_error_and_leaves_nothing(fsg, tmp_path, name, message):
    *_, lap = fsg
    (tmp_path / "run.d").mkdir()
    with pytest.raises(ValueError, match=message):
        plots.save_figure(plots.plot_speed(lap), tmp_path / name)
    assert plt.get_fignums() == []  # closed although the save failed
    assert [p.name for p in tmp_path.rglob("*")] == ["run.d"]


def test_an_unwritable_target_names_it_and_closes_the_figure(fsg, tmp_path):
    *_, lap = fsg
    target = tmp_path / "speed.png"
    target.mkdir()  # a folder where the file should go
    with pytest.raises(OSError, match=r"speed\.png"):
        plots.save_figure(plots.plot_speed(lap), target)
    assert plt.get_fignums() == []
    assert [p.name for p in tmp_path.iterdir()] == ["speed.png"] and target.is_dir()


def test_tornado_of_a_sensitivity_table(tmp_path):
    """One pair of bars per evaluated parameter (the largest effect on top), hatched where the
    response is not smooth; a parameter without a figure is left out."""
    from lapsim.studies.sensitivity import sensitivity

    track, car = lapsim.load_track("small_track"), lapsim.load_vehicle("fsae")
    result = sensitivity(track, car)  # the default set: the rev limit is not evaluated (fsae)
    ax = plots.plot_tornado(result)
    finite = [r for r in result.rows if np.isfinite(r.sensitivity)]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert len(labels) == len(finite) == len(result.rows) - 1
    biggest = max(finite, key=lambda r: abs(r.sensitivity))
    assert labels[-1] == f"{biggest.param} {biggest.step}"  # on top
    bars = ax.patches
    assert len(bars) == 2 * len(finite)
    hatched = sum(1 for b in bars if b.get_hatch())
    assert hatched == 2 * sum(1 for r in finite if not r.smooth)
    plots.save_figure(ax, tmp_path / "tornado.png")
    assert png_size(tmp_path / "tornado.png")[0] == 9 * DPI


def test_speed_over_the_pedals(fsg, tmp_path):
    """speed.png of the command line: the speed axes over the throttle and brake, one
    distance axis; the brake is drawn downwards, both in % of full."""
    _, _, lap = fsg
    ax = plots.plot_drive(lap)
    pedals = ax.pedal_axis
    assert pedals.get_shared_x_axes().joined(ax, pedals)
    throttle, brake = pedals.collections[:2]
    for poly, trace, sign in ((throttle, lap.throttle, 1.0), (brake, lap.brake, -1.0)):
        ys = sign * poly.get_paths()[0].vertices[:, 1]
        assert ys.max() == pytest.approx(100.0 * trace.max())
        assert ys.min() == pytest.approx(0.0, abs=1e-12)
    assert pedals.get_ylabel() == "brake | throttle [%]"
    plots.save_figure(ax, tmp_path / "speed.png")
    assert png_size(tmp_path / "speed.png") == (11 * DPI, int(6.5 * DPI))
