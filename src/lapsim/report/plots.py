"""Plots of a simulated lap. Every ``plot_*`` takes an optional ``ax`` and returns it.

Matplotlib is imported inside the functions so that importing lapsim stays quick.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from lapsim.simulate.result import LapResult
    from lapsim.track.track import Track

_MPS_TO_KMH = 3.6


#: Figure margins (fractions of the figure) of each kind of figure. Fixed margins instead of
#: matplotlib's constrained layout, which measures every label on every draw: a third of the
#: time of a figure.
_MARGINS = {
    "map": {"left": 0.1, "right": 0.97, "bottom": 0.07, "top": 0.95},
    "trace": {"left": 0.065, "right": 0.945, "bottom": 0.12, "top": 0.91},
    "small": {"left": 0.12, "right": 0.97, "bottom": 0.13, "top": 0.88},
    "wide": {"left": 0.08, "right": 0.98, "bottom": 0.12, "top": 0.86},
    "tornado": {"left": 0.3, "right": 0.97, "bottom": 0.12, "top": 0.86},
}


def _new_axes(ax: Axes | None, figsize: tuple[float, float], kind: str = "small") -> Axes:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    fig.subplots_adjust(**_MARGINS[kind])
    return ax


def warm_up() -> None:
    """Draw a small figure with text to nowhere: loads the fonts and everything else a first
    figure loads, so that the next one is drawn at full speed."""
    import io

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2.0, 2.0))
    ax.plot([0.0, 1.0], [0.0, 1.0], label="x")
    ax.legend()
    ax.set_title("warm-up")
    ax.set_xlabel("x [m]")
    fig.savefig(io.BytesIO(), format="png", dpi=40)
    plt.close(fig)


def gear_changes(lap: LapResult) -> np.ndarray:
    """Indices of the points where a new gear is engaged."""
    return np.flatnonzero(np.diff(lap.gear)) + 1


Corner = Literal["lower left", "lower right", "upper left", "upper right"]
#: Legend locations by corner of the axes, keyed by (right, top).
_CORNERS: dict[tuple[int, int], Corner] = {
    (0, 0): "lower left",
    (1, 0): "lower right",
    (0, 1): "upper left",
    (1, 1): "upper right",
}


def emptiest_corner(ax: Axes, x: np.ndarray, y: np.ndarray, share: float = 0.3) -> Corner:
    """The legend location of the corner of ``ax`` that the points ``x, y`` cover least: a
    quick stand-in for matplotlib's ``loc="best"``, which measures every artist (slow with
    the hundreds of gear labels of a circuit). ``share`` is the corner's size, a fraction of
    each axis. [-]

    >>> import matplotlib.figure
    >>> ax = matplotlib.figure.Figure().add_subplot(xlim=(0, 1), ylim=(0, 1))
    >>> emptiest_corner(ax, np.array([0.1, 0.9, 0.9]), np.array([0.9, 0.1, 0.9]))
    'lower left'
    """
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    u = (np.asarray(x, dtype=float) - x0) / ((x1 - x0) or 1.0)
    v = (np.asarray(y, dtype=float) - y0) / ((y1 - y0) or 1.0)
    counts: dict[Corner, int] = {}
    for (right, top), name in _CORNERS.items():
        in_u = u >= 1.0 - share if right else u <= share
        in_v = v >= 1.0 - share if top else v <= share
        counts[name] = int(np.count_nonzero(in_u & in_v))
    return min(counts, key=counts.__getitem__)  # ties: the first, lower left


def plot_track_speed(lap: LapResult, track: Track | None = None, ax: Axes | None = None) -> Axes:
    """The driven line coloured by speed, with the track boundaries and the gear changes.

    Parameters
    ----------
    lap : LapResult
        The simulated lap.
    track : Track, optional
        Draws its boundaries when given.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when omitted.
    """
    from matplotlib.collections import LineCollection

    ax = _new_axes(ax, (8.0, 7.0), "map")
    if track is not None:
        for b in (track.left_boundary, track.right_boundary):
            xb = np.append(b[:, 0], b[0, 0]) if track.closed else b[:, 0]
            yb = np.append(b[:, 1], b[0, 1]) if track.closed else b[:, 1]
            ax.plot(xb, yb, color="0.45", lw=0.8)
    x, y = lap.x, lap.y
    if lap.closed:
        x, y = np.append(x, x[0]), np.append(y, y[0])
    pts = np.column_stack([x, y]).reshape(-1, 1, 2)
    segs = np.concatenate([pts[:-1], pts[1:]], axis=1)
    speed_kmh = lap.speed * _MPS_TO_KMH
    lc = LineCollection(list(segs), cmap="viridis", linewidths=2.5)
    lc.set_array(speed_kmh[: len(segs)])
    ax.add_collection(lc)
    ax.figure.colorbar(lc, ax=ax, label="speed [km/h]", shrink=0.8)
    idx = gear_changes(lap)
    ax.plot(lap.x[0], lap.y[0], marker="s", color="k", ms=6, label="start")
    ax.set_aspect("equal")
    ax.autoscale_view()
    if idx.size:
        changes = ax.scatter(
            lap.x[idx], lap.y[idx], s=18, color="crimson", zorder=3, label="gear change"
        )
        for i in idx:
            ax.annotate(
                str(int(lap.gear[i])),
                (lap.x[i], lap.y[i]),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
                color="crimson",
            )
        ax.legend(handles=[changes], loc=emptiest_corner(ax, x, y), fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{lap.track or 'line'} - {lap.vehicle}: {lap.lap_time:.3f} s")
    return ax


def plot_speed(lap: LapResult, ax: Axes | None = None) -> Axes:
    """Speed and the vehicle-dynamics bound against distance, with the gear on a second axis.

    Returns the speed axis; the gear axis is ``ax.gear_axis``.
    """
    ax = _new_axes(ax, (11.0, 4.5), "trace")
    d = lap.distance
    bound = np.minimum(lap.speed_bound, 1.25 * lap.speed.max()) * _MPS_TO_KMH
    ax.plot(d, bound, color="0.6", lw=1.0, label="vehicle-dynamics bound")
    ax.plot(d, lap.speed * _MPS_TO_KMH, color="C0", lw=1.6, label="speed")
    ax.set_xlabel("distance [m]")
    ax.set_ylabel("speed [km/h]")
    ax.set_xlim(d[0], d[-1])
    ax.set_ylim(0.0, 1.3 * lap.speed.max() * _MPS_TO_KMH)
    ax.grid(alpha=0.3)
    gear_ax = ax.twinx()
    gear_ax.step(d, lap.gear, where="post", color="C3", lw=1.0, alpha=0.8, label="gear")
    gear_ax.set_ylabel("gear [-]")
    gear_ax.set_ylim(0.0, 2.0 * max(int(lap.gear.max()), 1) + 0.5)
    gear_ax.set_yticks(range(1, int(lap.gear.max()) + 1))
    lines = ax.get_legend_handles_labels()
    lines2 = gear_ax.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="upper right", fontsize=8)
    ax.set_title(f"{lap.track or 'line'} - {lap.vehicle}: {lap.lap_time:.3f} s")
    ax.gear_axis = gear_ax  # type: ignore[attr-defined]
    return ax


def plot_pedals(lap: LapResult, ax: Axes | None = None) -> Axes:
    """Throttle and brake (shares of full throttle and of the maximum brake force) against
    distance, brake drawn downwards."""
    ax = _new_axes(ax, (11.0, 2.5), "trace")
    d = lap.distance
    ax.fill_between(d, 0.0, 100.0 * lap.throttle, color="C2", alpha=0.6, lw=0, label="throttle")
    ax.fill_between(d, 0.0, -100.0 * lap.brake, color="C3", alpha=0.6, lw=0, label="brake")
    ax.axhline(0.0, color="0.3", lw=0.6)
    ax.set_xlim(d[0], d[-1])
    ax.set_ylim(-105.0, 105.0)
    ax.set_yticks([-100, -50, 0, 50, 100], ["100", "50", "0", "50", "100"])
    ax.set_ylabel("brake | throttle [%]")
    ax.set_xlabel("distance [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8, ncol=2)
    return ax


def line_words(result) -> str:
    """What a study's plot title says of its line and its gears: ``" on the mincurv line
    (optimal gears)"`` (from the result's ``line_headline`` or its
    :class:`~lapsim.studies.line.StudyLine`, and its ``gears``), or ""."""
    words = getattr(result, "line_headline", "")
    if not words and getattr(result, "line", None) is not None:
        words = getattr(result.line, "headline", "")
    from lapsim.studies.schedules import driven_gears, gears_words

    gears = driven_gears(result)
    if gears is not None:
        words = f"{words} {gears_words(gears)}".strip()
    return f" {words}" if words else ""


def plot_drive(lap: LapResult, line: str = "") -> Axes:
    """Speed, the bound and the gear (:func:`plot_speed`) over the throttle and brake
    (:func:`plot_pedals`), on one distance axis; returns the speed axes (the pedal axes is
    ``ax.pedal_axis``)."""
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(11.0, 6.5), sharex=True, gridspec_kw={"height_ratios": [3.0, 1.2]}
    )
    fig.subplots_adjust(left=0.065, right=0.945, bottom=0.09, top=0.93, hspace=0.08)
    plot_speed(lap, ax=top)
    if line:  # the line the lap drove, in the title ("on the mincurv line")
        top.set_title(f"{lap.track or 'line'} - {lap.vehicle} {line}: {lap.lap_time:.3f} s")
    top.set_xlabel("")
    plot_pedals(lap, ax=bottom)
    top.pedal_axis = bottom
    return top


def save_figure(ax: Axes, path) -> None:
    """Save the figure of ``ax`` atomically and close it (also when the save fails).

    The file's extension gives the format (``.png``, ``.svg``, ``.pdf``, ...).
    """
    from pathlib import Path

    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    from lapsim.io.atomic import atomic_path

    fig = ax.figure
    assert isinstance(fig, Figure)  # not a SubFigure, which cannot be saved on its own
    try:
        fmt = Path(path).suffix[1:].lower()
        if not fmt:
            raise ValueError(f"{path}: no file extension to tell the image format (.png, .svg)")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=130, format=fmt)
    finally:
        plt.close(fig)


def plot_line(result, track: Track, ax: Axes | None = None, gate_every: int | None = None) -> Axes:
    """An optimized line coloured by speed, over the track with its gates.

    Parameters
    ----------
    result : LineResult
        The optimization result (its lap gives the speed along the line).
    track : Track
        The track: boundaries and gates are drawn.
    gate_every : int, optional
        Draw every k-th gate (default: about 150 gates in all).
    """
    ax = plot_track_speed(result.lap, track, ax=ax)
    n = len(track.x)
    k = gate_every or max(1, n // 150)
    left, right = track.gate_left[::k], track.gate_right[::k]
    from matplotlib.collections import LineCollection

    gates = np.stack([left, right], axis=1)
    ax.add_collection(LineCollection(list(gates), colors="0.75", linewidths=0.5, zorder=0))
    ax.set_title(
        f"{track.name} - {result.lap.vehicle}: {result.method} line, {result.lap_time:.3f} s"
    )
    return ax


def plot_convergence(result, ax: Axes | None = None) -> Axes:
    """Lap time against iteration of an optimization (empty axes if it keeps no history)."""
    ax = _new_axes(ax, (7.0, 4.0))
    hist = np.asarray(result.history, dtype=float)
    if hist.size:
        from matplotlib.ticker import MaxNLocator

        ax.plot(np.arange(hist.size), hist, marker="o", ms=3, lw=1.2)
        ax.set_xlim(0, max(hist.size - 1, 1))
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    else:
        ax.text(
            0.5, 0.5, f"{result.method}: no iterations to show", ha="center", transform=ax.transAxes
        )
    ax.set_xlabel("iteration [-]")
    ax.set_ylabel("lap time [s]")
    ax.grid(alpha=0.3)
    ax.set_title(f"{result.method}: {result.status}, {result.lap_time:.3f} s")
    return ax


def plot_tornado(result, ax: Axes | None = None) -> Axes:
    """A sensitivity table (:class:`lapsim.studies.sensitivity.SensitivityResult`) as a
    tornado: the lap time at each parameter's minus and plus step against the car as it is,
    the largest effect on top; a parameter whose response is not smooth is hatched."""
    rows = sorted(
        (r for r in result.rows if np.isfinite(r.sensitivity)), key=lambda r: abs(r.sensitivity)
    )
    made = ax is None
    height = 1.4 + 0.45 * max(len(rows), 1)  # [in]
    ax = _new_axes(ax, (9.0, height), "tornado")
    if made:  # room in inches for the two-line title and the axis label, however few rows
        ax.figure.subplots_adjust(top=1.0 - 0.55 / height, bottom=0.5 / height)
    base = result.lap_time
    y = np.arange(len(rows))
    for k, r in enumerate(rows):
        hatch = None if r.smooth else "//"
        for value, shown, color in (
            (r.lap_time_minus - base, r.shown_minus, "C0"),
            (r.lap_time_plus - base, r.shown_plus, "C3"),
        ):
            ax.barh(y[k], value, color=color, alpha=0.8, hatch=hatch, edgecolor="0.3", lw=0.4)
            ax.annotate(
                shown,
                (value, y[k]),
                xytext=(3 if value >= 0 else -3, 0),
                textcoords="offset points",
                ha="left" if value >= 0 else "right",
                va="center",
                fontsize=7,
            )
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y, [f"{r.param} {r.step}" for r in rows], fontsize=8)
    ax.set_xlabel(f"lap time change [s] (car as it is: {base:.3f} s)")
    ax.grid(axis="x", alpha=0.3)
    from matplotlib.patches import Patch

    ax.legend(
        handles=[
            Patch(color="C0", alpha=0.8, label="minus one step"),
            Patch(color="C3", alpha=0.8, label="plus one step"),
            Patch(facecolor="w", edgecolor="0.3", hatch="//", label="not smooth"),
        ],
        loc="lower right",
        fontsize=7,
    )
    ax.margins(x=0.18)  # room for the value labels at the bar ends
    ax.set_title(
        f"{result.track} - {result.vehicle}\nlap-time sensitivities{line_words(result)}, "
        "gear schedules shared",
        fontsize=10,
    )
    return ax


def plot_shift_gains(result, ax: Axes | None = None) -> Axes:
    """Time gained per shift of a shift-point search
    (:class:`lapsim.studies.shifts.ShiftResult`), each bar labelled with its gears and where
    the shift now begins."""
    ax = _new_axes(ax, (11.0, 4.5), "wide")
    shifts = result.shifts
    x = np.arange(1, len(shifts) + 1)
    gains = np.array([s.time_gained for s in shifts])
    colors = ["C2" if s.to_gear > s.from_gear else "C0" for s in shifts]
    ax.bar(x, gains, color=colors, alpha=0.85)
    for k, s in enumerate(shifts):
        ax.annotate(
            f"{s.from_gear}-{s.to_gear} @ {s.location:.0f} m",
            (x[k], gains[k]),
            xytext=(0, 3),
            textcoords="offset points",
            rotation=90,
            ha="center",
            va="bottom",
            fontsize=6,
        )
    ax.set_xlabel("shift [-] (green up, blue down)")
    ax.set_ylabel("time gained [s]")
    from matplotlib.ticker import MaxNLocator

    ax.set_xlim(0.4, len(shifts) + 0.6)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    top = max(float(gains.max()) if gains.size else 0.0, 1e-3)
    ax.set_ylim(0.0, 1.35 * top)
    ax.grid(axis="y", alpha=0.3)
    seed_gain = result.baseline.lap_time - result.seed_lap_time
    start = (
        f"the dynamic programme's schedule {-seed_gain:+.3f} s, then "
        if result.method == "global"
        else ""
    )
    ax.set_title(
        f"{result.lap.track or 'line'} - {result.lap.vehicle}{line_words(result)}: "
        f"{result.baseline.lap_time:.3f} s -> {result.lap.lap_time:.3f} s\n"
        f"{start}moving single shifts (bars)",
        fontsize=10,
    )
    return ax


def plot_gearing(result, ax: Axes | None = None) -> Axes:
    """The candidates of a gearing search (:class:`lapsim.studies.gearing.GearingResult`):
    lap time against final drive, the car's own and the one found marked."""
    ax = _new_axes(ax, (8.0, 4.5), "small")
    ok = [e for e in result.evaluations if e["feasible"] and np.isfinite(e["lap_time_s"])]
    fd = np.array([e["final_drive"] for e in ok])
    t = np.array([e["lap_time_s"] for e in ok])
    order = np.argsort(fd)
    ax.plot(fd[order], t[order], "o", ms=3, color="C0", alpha=0.7, label="candidates")
    base_fd = result.baseline_final_drive
    ax.plot([base_fd], [result.baseline.lap_time], "s", color="k", ms=7, label="the car's own")
    ax.plot([result.final_drive], [result.lap.lap_time], "*", color="C3", ms=12, label="found")
    ax.set_xlabel("final drive [-]")
    ax.set_ylabel("lap time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        f"{result.lap.track or 'line'} - {result.lap.vehicle}{line_words(result)}: "
        f"{result.baseline.lap_time:.3f} s -> {result.lap.lap_time:.3f} s",
        fontsize=10,
    )
    return ax


def plot_pressure(result, ax: Axes | None = None) -> Axes:
    """A tyre-pressure search (:class:`lapsim.studies.tire_pressure.PressureResult`): lap time
    against pressure, the sweep and the guesses' searches, the car's own and the one found."""
    ax = _new_axes(ax, (8.0, 4.5), "small")
    from lapsim.units import unit_factor

    psi = unit_factor("psi", "Pa")
    ev = result.evaluations
    sweep = [e for e in ev if e["source"] == "sweep"]
    rest = [e for e in ev if e["source"] != "sweep"]
    ax.plot(
        [e["pressure_psi"] for e in sweep],
        [e["lap_time_s"] for e in sweep],
        "o-",
        ms=3,
        color="C0",
        label="sweep",
    )
    if rest:
        ax.plot(
            [e["pressure_psi"] for e in rest],
            [e["lap_time_s"] for e in rest],
            "x",
            color="C1",
            label="searches from the guesses",
        )
    ax.plot(
        [result.baseline_pressure / psi],
        [result.baseline.lap_time],
        "s",
        color="k",
        ms=7,
        label="the car's own",
    )
    if result.pressure is not None:
        ax.plot(
            [result.pressure / psi], [result.lap.lap_time], "*", color="C3", ms=12, label="found"
        )
    ax.set_xlabel("tyre pressure [psi]")
    ax.set_ylabel("lap time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    found = "flat" if result.pressure is None else f"{result.pressure / psi:.2f} psi"
    ax.set_title(
        f"{result.lap.track or 'line'} - {result.lap.vehicle}{line_words(result)}: {found}, "
        f"{result.lap.lap_time:.3f} s",
        fontsize=10,
    )
    return ax


def plot_tire_fit(fit, data, ax: Axes | None = None) -> Axes:
    """A fitted grip surface (:class:`lapsim.vehicle.tire_fit.TireFit`) with its
    measurements (:class:`lapsim.io.tire_data.TireData`): friction against speed, a line per
    measured pressure."""
    ax = _new_axes(ax, (8.0, 4.5), "small")
    from lapsim.units import unit_factor

    psi = unit_factor("psi", "Pa")
    pressures = np.unique(np.round(data.pressure, 6))
    if pressures.size > 8:
        pressures = np.quantile(data.pressure, np.linspace(0.0, 1.0, 6))
    lo, hi = fit.surface.speed_range
    speed = np.linspace(lo, hi, 100)
    for k, p in enumerate(pressures):
        color = f"C{k % 10}"
        fitted = fit.predict(np.full_like(speed, p), speed)
        ax.plot(speed, fitted, "-", color=color, label=f"{p / psi:.3g} psi")
        near = np.abs(data.pressure - p) <= 1e-6 * p
        ax.plot(data.speed[near], data.mu[near], "o", ms=3, color=color)
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("friction coefficient [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    at = "" if fit.load_ref is None else f" (lines at the reference load, {fit.load_ref:.0f} N)"
    ax.set_title(
        f"{data.name}: {fit.points} points, R^2 = {fit.r_squared:.4f}, RMS = {fit.rms:.3g}{at}",
        fontsize=10,
    )
    return ax


def plot_sweep(result, ax: Axes | None = None) -> Axes:
    """A design sweep (:class:`lapsim.studies.sweep.SweepResult`): lap time against the one
    parameter, a heat map over two, or against each parameter of a hypercube (the first
    panel returned)."""
    ok = [r for r in result.done if r["status"] == "ok"]
    axes_list = result.axes
    t = np.array([r["lap_time_s"] for r in ok])
    best = result.best()
    grid = result.design == "grid" and len(axes_list) == 2
    if len(axes_list) == 1 or not grid:
        import matplotlib.pyplot as plt

        n = len(axes_list)
        fig, panels = plt.subplots(1, n, figsize=(max(8.0, 3.2 * n), 4.5), squeeze=False)
        fig.subplots_adjust(**_MARGINS["small"])
        for a, pan in zip(axes_list, panels[0], strict=True):
            x = np.array([r[a.column] for r in ok])
            order = np.argsort(x)
            style = "o-" if n == 1 else "o"
            pan.plot(x[order], t[order], style, ms=3, color="C0")
            if best is not None:
                pan.plot([best[a.column]], [best["lap_time_s"]], "*", color="C3", ms=12)
            pan.set_xlabel(a.column)
            pan.grid(alpha=0.3)
        panels[0][0].set_ylabel("lap time [s]")
        panels[0][0].set_title(f"{len(ok)} points{line_words(result)}", fontsize=10)
        return panels[0][0]
    ax = _new_axes(ax, (8.0, 5.5), "small")
    a, b = axes_list
    xs, ys = np.unique([r[a.column] for r in ok]), np.unique([r[b.column] for r in ok])
    z = np.full((len(ys), len(xs)), np.nan)
    for r in ok:
        z[np.searchsorted(ys, r[b.column]), np.searchsorted(xs, r[a.column])] = r["lap_time_s"]
    mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis_r")
    ax.figure.colorbar(mesh, ax=ax, label="lap time [s]")
    if best is not None:
        ax.plot([best[a.column]], [best[b.column]], "*", color="C3", ms=14)
    ax.set_xlabel(a.column)
    ax.set_ylabel(b.column)
    ax.set_title(f"{len(ok)} points{line_words(result)}", fontsize=10)
    return ax
