"""Plots of the suspension: wheel travel along a lap and the feasible spring rates.

Same conventions as :mod:`lapsim.report.plots` (an optional ``ax`` in, the axes out).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lapsim.report.plots import _new_axes, line_words

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from lapsim.simulate.result import LapResult

_M_TO_MM = 1e3
_WHEELS = ("front left", "front right", "rear left", "rear right")


def plot_travel(lap: LapResult, ax: Axes | None = None, line: str = "") -> Axes:
    """Compression of each wheel from its static ride height against distance, the bump and
    droop travel available, and in red where the suspension would bottom out; ``line`` what
    the title says of the line (``"on the mincurv line"``)."""
    travel = lap.suspension
    if travel is None:
        raise ValueError("plot_travel: the lap's car has no [suspension]")
    ax = _new_axes(ax, (11.0, 4.5), "trace")
    d = lap.distance
    for k, name in enumerate(_WHEELS):
        style = "-" if k % 2 else "--"
        ax.plot(d, travel.wheels[k] * _M_TO_MM, style, lw=0.9, color=f"C{k // 2}", label=name)
    bump, droop = travel.bump * _M_TO_MM, -travel.droop * _M_TO_MM
    ax.axhline(bump, color="C3", lw=1.2, label=f"bump stop ({bump:.1f} mm)")
    ax.axhline(droop, color="0.4", lw=1.0, ls=":", label=f"full droop ({droop:.1f} mm)")
    hit = travel.bottoming
    if np.any(hit):
        top = max(bump, float(travel.used.max()) * _M_TO_MM) * 1.05
        ax.fill_between(d, bump, top, where=hit, color="C3", alpha=0.3, lw=0, label="bottoming")
    ax.set_xlim(d[0], d[-1])
    ax.set_xlabel("distance [m]")
    ax.set_ylabel("wheel compression from ride height [mm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8, ncol=3)
    front, rear = travel.margins()
    state = "bottoms out" if min(front, rear) < 0.0 else "stays off the bump stops"
    ax.set_title(
        f"{lap.track or 'line'} - {lap.vehicle}{' ' + line if line else ''}: {state}; "
        "least bump travel left "
        f"{front * _M_TO_MM:.1f} mm front, {rear * _M_TO_MM:.1f} mm rear",
        fontsize=10,
    )
    return ax


def plot_springs(result, ax: Axes | None = None) -> Axes:
    """A spring study (:class:`lapsim.studies.springs.SpringsResult`): per weight distribution,
    the region of front and rear rates that keeps the suspension off the bump stops (its
    boundary the pairs that just touch them), the car's own rates and the rates found."""
    from lapsim.units import from_si

    ax = _new_axes(ax, (8.0, 6.0), "small")
    for k, study in enumerate(result.weights):
        colour = f"C{k}"
        grid = study.grid
        if grid:
            fronts = sorted({e.rate_front for e in grid})
            rears = sorted({e.rate_rear for e in grid})
            margin = np.full((len(rears), len(fronts)), np.nan)
            for e in grid:
                value = e.margin if e.ran else np.nan
                margin[rears.index(e.rate_rear), fronts.index(e.rate_front)] = value
            x = [from_si(f, "lbf/in") for f in fronts]
            y = [from_si(r, "lbf/in") for r in rears]
            if np.nanmax(margin) >= 0.0 and len(x) > 1 and len(y) > 1:
                ax.contourf(x, y, margin, levels=[0.0, np.inf], colors=[colour], alpha=0.12)
                if np.nanmin(margin) < 0.0:
                    ax.contour(x, y, margin, levels=[0.0], colors=[colour], linewidths=1.5)
        label = f"{study.weight_front:.0%} front"
        if study.found is not None:
            ax.plot(
                from_si(study.found.rate_front, "lbf/in"),
                from_si(study.found.rate_rear, "lbf/in"),
                "*",
                ms=13,
                color=colour,
                markeredgecolor="k",
                label=f"{label}: found",
            )
        else:
            ax.plot([], [], "*", color=colour, label=f"{label}: {study.status}")
        for g in study.guesses:
            ax.plot(
                from_si(g.found.rate_front, "lbf/in"),
                from_si(g.found.rate_rear, "lbf/in"),
                "x",
                ms=5,
                color=colour,
            )
    own = result.weights[0].own
    ax.plot(
        from_si(own.rate_front, "lbf/in"),
        from_si(own.rate_rear, "lbf/in"),
        "s",
        color="k",
        ms=7,
        label="the car's own",
    )
    (flo, fhi), (rlo, rhi) = result.bounds
    ax.set_xlim(from_si(flo, "lbf/in"), from_si(fhi, "lbf/in"))
    ax.set_ylim(from_si(rlo, "lbf/in"), from_si(rhi, "lbf/in"))
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    ax.set_xscale("log")  # the grid's rates are geometric steps
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 3.0, 5.0)))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("front spring rate [lbf/in]")
    ax.set_ylabel("rear spring rate [lbf/in]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    goal = "least stiffness" if result.objective == "stiffness" else "fastest lap"
    ax.set_title(
        f"{result.lap.track or 'line'} - {result.lap.vehicle}{line_words(result)}: springs "
        f"off the bump stops (shaded), {goal} (stars)",
        fontsize=10,
    )
    return ax


def plot_axle_pressures(result, ax: Axes | None = None) -> Axes:
    """A per-axle tyre-pressure search (:class:`lapsim.studies.axle_pressures.
    AxlePressureResult`): the grid's lap time over front and rear pressure, each guess's end,
    the car's own pair and the pair found."""
    from lapsim.units import from_si

    ax = _new_axes(ax, (7.5, 6.0), "small")
    fronts = sorted({f for f, _, _ in result.grid})
    rears = sorted({r for _, r, _ in result.grid})
    if len(fronts) > 1 and len(rears) > 1:
        times = np.full((len(rears), len(fronts)), np.nan)
        for f, r, t in result.grid:
            times[rears.index(r), fronts.index(f)] = t
        x = [from_si(f, "psi") for f in fronts]
        y = [from_si(r, "psi") for r in rears]
        filled = ax.contourf(x, y, times, levels=14, cmap="viridis_r")
        ax.figure.colorbar(filled, ax=ax, label="lap time [s]")
    for g in result.guesses:
        ax.plot(
            [from_si(g.guess[0], "psi"), from_si(g.pressures[0], "psi")],
            [from_si(g.guess[1], "psi"), from_si(g.pressures[1], "psi")],
            ":x",
            color="w",
            lw=0.8,
            ms=5,
        )
    own = result.baseline_pressures
    ax.plot(
        from_si(own[0], "psi"), from_si(own[1], "psi"), "s", color="k", ms=7, label="the car's own"
    )
    if result.pressures is not None:
        ax.plot(
            from_si(result.pressures[0], "psi"),
            from_si(result.pressures[1], "psi"),
            "*",
            color="C3",
            markeredgecolor="k",
            ms=14,
            label="found",
        )
    ax.set_xlabel("front tyre pressure [psi]")
    ax.set_ylabel("rear tyre pressure [psi]")
    ax.legend(fontsize=8, loc="upper right")
    from lapsim.studies.axle_pressures import pair_text

    found = "flat" if result.pressures is None else pair_text(result.pressures)
    ax.set_title(
        f"{result.lap.track or 'line'} - {result.lap.vehicle}{line_words(result)}: {found}, "
        f"{result.lap.lap_time:.3f} s",
        fontsize=10,
    )
    return ax
