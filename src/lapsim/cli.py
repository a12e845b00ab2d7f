"""The ``lapsim`` command line: parse, call the API, write files, exit code.

Bad input ends with a one-line ``error: ...`` message on stderr and exit code 2, never a
traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from lapsim import __version__
from lapsim.errors import LapsimError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Lap-time simulation on real circuits and Formula Student courses.",
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lapsim {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
) -> None:
    """lapsim: the fastest speed, gear and pedal inputs at every metre of a circuit."""


def _parse_sets(values: list[str]) -> list[str]:
    for item in values:
        if "=" not in item or item.startswith("="):
            raise LapsimError(f"--set takes KEY=VALUE (e.g. engine.rev_limit=7100rpm), got {item!r}")
    return values


@app.command()
def simulate(
    track: Annotated[str, typer.Option("--track", "-t", help="Bundled track name or file.")],
    car: Annotated[str, typer.Option("--car", "-c", help="Bundled car name or TOML file.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for lap.csv, summary.json, plots.")],
    line: Annotated[
        Path | None, typer.Option("--line", help="Line to drive: CSV with lambda or x_m,y_m.")
    ] = None,
    step_m: Annotated[
        float | None, typer.Option("--step-m", help="Resampling step [m] (default 2 / 0.5 FS).")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a car field: KEY=VALUE with units, repeatable."),
    ] = None,
    sectors: Annotated[int, typer.Option("--sectors", help="Number of equal sectors.")] = 3,
    plots: Annotated[bool, typer.Option("--plots/--no-plots", help="Write the PNG plots.")] = True,
) -> None:
    """Simulate the fastest lap along a line and write its speed/gear/pedal profile."""
    from lapsim.io.atomic import write_text_atomic
    from lapsim.io.vehicle_files import load_vehicle
    from lapsim.simulate.lap import simulate_lap
    from lapsim.track.catalog import load_track

    if step_m is not None and not step_m > 0:
        raise LapsimError(f"--step-m must be > 0 m, got {step_m}")
    vehicle = load_vehicle(car, overrides=_parse_sets(set_ or []))
    trk = load_track(track, step=step_m)
    line_arg = None
    if line is not None:
        from lapsim.io.line_files import read_line

        data = read_line(line)
        if "lambda" in data and data["lambda"].shape[0] == trk.x.shape[0]:
            line_arg = data["lambda"]
        elif "x" in data:
            import numpy as np

            line_arg = np.column_stack([data["x"], data["y"]])
        else:
            raise LapsimError(
                f"{line}: {data['lambda'].shape[0]} lambda values but the track has "
                f"{trk.x.shape[0]} gates at this step; add x_m,y_m columns or use the same --step-m"
            )
    lap = simulate_lap(trk, vehicle, line=line_arg, sectors=sectors)
    out.mkdir(parents=True, exist_ok=True)
    lap.to_csv(out / "lap.csv")
    summary = lap.summary()
    summary["step_m"] = float(trk.step)
    summary["line"] = str(line) if line is not None else "centerline"
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    if plots:
        import matplotlib

        matplotlib.use("Agg")
        from lapsim.report.plots import plot_speed, plot_track_speed, save_figure

        save_figure(plot_track_speed(lap, trk), out / "track_speed.png")
        save_figure(plot_speed(lap), out / "speed.png")
    s = summary
    typer.echo(
        f"{s['track']} / {s['car']}: lap {s['lap_time_s']:.3f} s over {s['length_m']:.0f} m, "
        f"top {s['speed_max_mps'] * 3.6:.1f} km/h, min {s['speed_min_mps'] * 3.6:.1f} km/h, "
        f"sectors {', '.join(f'{t:.2f}' for t in s['sector_times_s'])} s -> {out}"
    )


def _parse_options(values: list[str]) -> dict:
    import ast

    out = {}
    for item in values:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise LapsimError(f"--option takes KEY=VALUE (e.g. max_iter=50), got {item!r}")
        try:
            out[key.strip()] = ast.literal_eval(raw.strip())
        except (ValueError, SyntaxError):
            out[key.strip()] = raw.strip()
    return out


def _write_line_outputs(result, trk, out: Path, plots: bool) -> dict:
    import numpy as np

    from lapsim.io.atomic import atomic_path, write_text_atomic

    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "line.csv") as tmp:
        result.line_dataframe(trk).to_csv(tmp, index=False, float_format="%.10g")
    result.lap.to_csv(out / "lap.csv")
    summary = result.summary()
    summary.update({k: v for k, v in result.lap.summary().items() if k not in summary})
    summary["step_m"] = float(trk.step)
    summary["lambda_min"] = float(np.min(result.lam))
    summary["lambda_max"] = float(np.max(result.lam))
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2, default=float) + "\n")
    if plots:
        import matplotlib

        matplotlib.use("Agg")
        from lapsim.report.plots import plot_convergence, plot_line, plot_speed, save_figure

        save_figure(plot_line(result, trk), out / "track_line.png")
        save_figure(plot_convergence(result), out / "convergence.png")
        save_figure(plot_speed(result.lap), out / "speed.png")
    return summary


@app.command()
def optimize(
    track: Annotated[str, typer.Option("--track", "-t", help="Bundled track name or file.")],
    car: Annotated[str, typer.Option("--car", "-c", help="Bundled car name or TOML file.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for line.csv, lap.csv, plots.")],
    method: Annotated[
        str,
        typer.Option("--method", "-m", help="centerline, shortest, mincurv, gates, mintime or all."),
    ] = "mincurv",
    step_m: Annotated[
        float | None, typer.Option("--step-m", help="Gate spacing [m] (default 2 / 0.5 FS).")
    ] = None,
    margin_m: Annotated[
        float | None, typer.Option("--margin-m", help="Clearance to the edges [m], default 0.25.")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a car field: KEY=VALUE with units, repeatable."),
    ] = None,
    option: Annotated[
        list[str] | None,
        typer.Option("--option", help="Method option KEY=VALUE (e.g. max_iter=50), repeatable."),
    ] = None,
    plots: Annotated[bool, typer.Option("--plots/--no-plots", help="Write the PNG plots.")] = True,
) -> None:
    """Find the fastest line (or compare every method with --method all)."""
    from rich.console import Console

    from lapsim.io.vehicle_files import load_vehicle
    from lapsim.optimize.api import METHODS, optimize_line
    from lapsim.optimize.common import lateral_limits
    from lapsim.track.catalog import load_track

    if step_m is not None and not step_m > 0:
        raise LapsimError(f"--step-m must be > 0 m, got {step_m}")
    if margin_m is not None and margin_m < 0:
        raise LapsimError(f"--margin-m must be >= 0 m, got {margin_m}")
    methods = list(METHODS) if method == "all" else [method]
    if method != "all" and method not in METHODS:
        raise LapsimError(f"unknown --method {method!r}; expected one of {', '.join(METHODS)} or all")
    options = _parse_options(option or [])
    if options and len(methods) > 1:
        raise LapsimError("--option applies to one method; give --method too")
    vehicle = load_vehicle(car, overrides=_parse_sets(set_ or []))
    trk = load_track(track, step=step_m)
    lateral_limits(trk, vehicle, margin_m)  # a car that does not fit fails here, for any method
    console = Console(stderr=True)
    rows, interrupted = [], False
    for name in methods:
        with console.status(f"{name}: starting", spinner="dots") as status:

            def progress(info: dict, _name: str = name, _status=status) -> None:
                lap = info.get("lap_time")
                text = f"{_name}: iteration {info.get('iteration', '?')}"
                if lap is not None:
                    text += f", lap {lap:.3f} s"
                if info.get("message"):
                    text += f" ({info['message']})"
                _status.update(text)

            result = optimize_line(trk, vehicle, name, margin=margin_m, progress=progress, **options)
        folder = out / name if len(methods) > 1 else out
        summary = _write_line_outputs(result, trk, folder, plots)
        rows.append(summary)
        flag = "" if result.success else f" [{result.status}: {result.message}]"
        typer.echo(
            f"{trk.name} / {vehicle.name} / {name}: lap {result.lap_time:.3f} s, "
            f"{result.iterations} iterations, {result.solve_time:.2f} s{flag} -> {folder}"
        )
        if result.status == "interrupted":  # Ctrl-C: the best line is saved; stop here
            interrupted = True
            break
    if len(methods) > 1:
        _write_comparison(rows, out)
    if interrupted:
        typer.echo("interrupted: the best line found so far is saved", err=True)
        raise typer.Exit(130)


def _write_comparison(rows: list[dict], out: Path) -> None:
    import pandas as pd
    from rich.console import Console
    from rich.table import Table

    from lapsim.io.atomic import atomic_path, write_text_atomic

    cols = ["method", "lap_time_s", "success", "status", "iterations", "solve_time_s"]
    df = pd.DataFrame([{c: r.get(c) for c in cols} for r in rows])
    base = df.loc[df["method"] == "centerline", "lap_time_s"]
    if len(base):
        df["delta_to_centerline_s"] = df["lap_time_s"] - float(base.iloc[0])
    with atomic_path(out / "comparison.csv") as tmp:
        df.to_csv(tmp, index=False, float_format="%.6f")
    write_text_atomic(out / "comparison.json", json.dumps(rows, indent=2, default=float) + "\n")
    table = Table(title="racing-line methods")
    for c in df.columns:
        table.add_column(c.replace("_s", " s").replace("_", " "))
    for _, r in df.iterrows():
        table.add_row(*[f"{v:.3f}" if isinstance(v, float) else str(v) for v in r])
    Console(width=140).print(table)


@app.command()
def tracks() -> None:
    """List the bundled tracks with length, width range and source."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from lapsim.track.catalog import list_tracks

    table = Table(title="bundled tracks")
    for col in ("name", "kind", "layout", "length [m]", "width [m]", "source"):
        table.add_column(escape(col), justify="right" if "[m]" in col else "left")
    for info in list_tracks():
        table.add_row(
            info.name, info.kind, "closed" if info.closed else "open", f"{info.length_m:.0f}",
            f"{info.width_min_m:.1f}-{info.width_max_m:.1f}", escape(info.source),
        )
    Console(width=160).print(table)


@app.command()
def cars(
    show: Annotated[
        str | None, typer.Option("--show", help="Print a car's full resolved file.")
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="Override a field before showing it.")
    ] = None,
) -> None:
    """List the bundled cars, or print one car with every key and unit (--show)."""
    from lapsim.io.vehicle_files import dump_vehicle_toml, list_vehicles, load_vehicle

    if show is not None:
        typer.echo(dump_vehicle_toml(load_vehicle(show, overrides=_parse_sets(set_ or []))), nl=False)
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="bundled cars")
    for col in ("name", "mass [kg]", "peak power [kW]", "description"):
        table.add_column(escape(col), justify="right" if "[" in col else "left")
    for info in list_vehicles():
        table.add_row(
            info.name, f"{info.mass:.0f}", f"{info.power_peak / 1000:.0f}", escape(info.description)
        )
    Console(width=160).print(table)


def main() -> None:
    """Entry point of the ``lapsim`` script."""
    try:
        code = app(standalone_mode=False)  # a typer.Exit comes back as its exit code
        if isinstance(code, int) and code:
            sys.exit(code)
    except LapsimError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:
        typer.echo(f"error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:  # click usage errors and the like
        import click

        if isinstance(exc, click.exceptions.Exit):
            sys.exit(exc.exit_code)
        if isinstance(exc, click.ClickException):
            exc.show()
            sys.exit(exc.exit_code)
        if isinstance(exc, click.exceptions.Abort):
            sys.exit(1)
        import os

        if os.environ.get("LAPSIM_DEBUG"):
            raise
        typer.echo(
            f"error: internal error ({type(exc).__name__}: {exc}); "
            "set LAPSIM_DEBUG=1 to see the traceback, and please report it",
            err=True,
        )
        sys.exit(1)


if __name__ == "__main__":
    main()
