"""The lap and line commands of ``lapsim`` (``simulate``, ``optimize``, ``tracks``, ``cars``,
``warmup``): parse, check, call the API, write one whole run, exit code. They are registered
on the command line in :mod:`lapsim.cli.app`.

Each command checks its arguments and its ``--out`` folder before any work, writes its files
into a temporary folder beside ``--out`` and moves it into place when everything is written
(:class:`lapsim.io.run_folder.RunFolder`). Errors are raised as :class:`LapsimError` (exit 2)
or :class:`Interrupted` (exit 130) and turned into one line by :func:`lapsim.cli.entry.main`.
"""

from __future__ import annotations

import math
from typing import Annotated

import typer

from lapsim import interrupt
from lapsim.cli.options import (
    CarOption,
    GearsOption,
    PlotsOption,
    SetOption,
    TrackOption,
    line_option,
    out_option,
    read_count,
    read_gears,
    read_number,
    step_option,
)
from lapsim.cli.running import Interrupted, argv, check_run, say_when_compiling, stopped_before
from lapsim.errors import LapsimError

#: Most sectors of ``simulate --sectors`` (the lap simulation's own limit).
MAX_SECTORS = 1000


def simulate(
    track: TrackOption,
    car: CarOption,
    out: Annotated[
        str, out_option("Folder for lap.csv, summary.json and the plots (one whole run).")
    ],
    line: Annotated[
        str | None,
        line_option(
            "Line to drive: a line.csv of 'lapsim optimize' (lambda per gate) or any CSV with "
            "x_m,y_m columns. Default: the track's reference line."
        ),
    ] = None,
    step_m: Annotated[str | None, step_option()] = None,
    set_: SetOption = None,
    sectors: Annotated[
        str,
        typer.Option(
            "--sectors", metavar="N", help=f"Number of equal sectors, 1 to {MAX_SECTORS}."
        ),
    ] = "3",
    plots: PlotsOption = True,
    driver: Annotated[
        list[str] | None,
        typer.Option(
            "--driver",
            metavar="KEY=VALUE",
            help="A limit of the human driver for drivability.csv and --drivable, SI units: "
            "steering_rate "
            "(road wheel, rad/s), throttle_apply_rate, throttle_release_rate, "
            "brake_apply_rate, brake_release_rate (full travel per s), pedal_change_time, "
            "shift_interval (s); repeatable.",
        ),
    ] = None,
    drivable: Annotated[
        bool,
        typer.Option(
            "--drivable",
            help="Write the lap a human with the --driver limits can drive (steering and pedal "
            "rates, pedal change, time between shifts), with its cost against the perfect "
            "driver's lap in summary.json.",
        ),
    ] = False,
    gears: GearsOption = "driver",
) -> None:
    """Simulate the fastest lap along a line and write its speed, gear and pedal profile."""
    from lapsim.cli import figures, outputs

    step = read_number("--step-m", step_m, "m")
    n_sectors = read_count("--sectors", sectors, MAX_SECTORS)
    sets = outputs.parse_sets(set_ or [])
    check_run(out, track, car)
    from lapsim.simulate.drivability import parse_limits

    limits = parse_limits(driver or [])
    schedule = read_gears(gears)
    with figures.started(plots) as drawer:
        _simulate_into(
            out, track, car, line, step, sets, n_sectors, drawer, limits, drivable, schedule
        )


def _simulate_into(
    out, track, car, line, step, sets, n_sectors, drawer, limits, drivable, gears
) -> None:
    """The body of :func:`simulate`, with its figures drawn by ``drawer``."""
    from lapsim.cli import outputs
    from lapsim.io.run_folder import RunFolder

    say_when_compiling()
    from lapsim.io import input_cache

    with RunFolder(out, command="simulate", argv=argv()) as folder:
        line_data = outputs.read_line_file(line)
        vehicle = input_cache.vehicle(car, overrides=sets)
        trk = input_cache.track(track, step=step)
        line_arg = outputs.line_for(line_data, line, trk)
        from lapsim.simulate.lap import simulate_lap  # the kernel: numba, after the inputs

        lap = simulate_lap(
            trk, vehicle, line=line_arg, sectors=n_sectors, line_label=line, gears=gears
        )
        perfect = lap
        if drivable and not interrupt.requested():
            lap = simulate_lap(
                trk,
                vehicle,
                line=line_arg,
                sectors=n_sectors,
                line_label=line,
                driver=limits,
                gears=gears,
            )
        if interrupt.requested():
            raise stopped_before("the lap was simulated", out)
        input_cache.keep_packed(vehicle)
        summary = outputs.write_simulation(folder.path, lap, trk, line, drawer, limits)
        summary["gears"] = gears
        if drivable:
            summary["drivable"] = outputs.drivable_summary(lap, perfect)
        status = "interrupted" if interrupt.requested() else "complete"
        summary["status"] = status
        outputs.write_json(folder.path / "summary.json", summary)  # last: the run is whole
        folder.commit(status)
    s = summary
    on = "on the centre line" if line is None else f"on the line of {line}"
    typer.echo(
        f"{s['track']} / {s['car']} {on}: lap {s['lap_time_s']:.3f} s ({gears} gears) over "
        f"{s['length_m']:.0f} m, "
        f"top {s['speed_max_mps'] * 3.6:.1f} km/h, min {s['speed_min_mps'] * 3.6:.1f} km/h, "
        f"sectors {', '.join(f'{t:.2f}' for t in s['sector_times_s'])} s -> {out}"
    )
    if "suspension" in s:
        sus = s["suspension"]
        left = min(sus["bump_left_front_m"], sus["bump_left_rear_m"])
        typer.echo(
            f"suspension: roll up to {math.degrees(sus['roll_max_rad']):.2f} deg; "
            + (
                f"bottoms out over {sus['bottoming_length_m']:.0f} m of the lap, up to "
                f"{-left * 1e3:.1f} mm past the bump stop (travel.png)"
                if left < 0.0
                else f"stays off the bump stops, {left * 1e3:.1f} mm left at the least"
            )
        )
    if drivable:
        d = s["drivable"]
        left = sum(s["drivability"]["demands"].values())
        typer.echo(
            f"drivable lap: {d['cost_s']:+.3f} s against the perfect driver's "
            f"{d['perfect_lap_time_s']:.3f} s; {left} place(s) still beyond the limits "
            "(drivability.csv)"
        )
    if status == "interrupted":
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the lap was complete and is saved in {out}"
        )


def _method_help() -> str:
    from lapsim.optimize.methods import OPTIONS

    keys = "; ".join(f"{m}: {', '.join(k) if k else '(none)'}" for m, k in OPTIONS.items())
    return (
        "Method option KEY=VALUE, repeatable; the keys each method takes: "
        + keys
        + ". See the method's docstring for units and defaults."
    )


def optimize(
    track: TrackOption,
    car: CarOption,
    out: Annotated[
        str,
        out_option(
            "Folder for line.csv, lap.csv, summary.json and the plots (with --method all: one "
            "subfolder per method and comparison.csv)."
        ),
    ],
    method: Annotated[
        str,
        typer.Option(
            "--method",
            "-m",
            metavar="METHOD",
            help="centerline, shortest, mincurv, gates, mintime, or all to compare them.",
        ),
    ] = "mincurv",
    step_m: Annotated[
        str | None,
        step_option("Gate spacing [m]; default 2 m on circuits, 0.5 m on Formula Student courses."),
    ] = None,
    margin_m: Annotated[
        str | None,
        typer.Option(
            "--margin-m",
            metavar="M",
            help="Clearance between the car's side and the track edge [m]; default 0.25 m.",
        ),
    ] = None,
    set_: SetOption = None,
    option: Annotated[
        list[str] | None, typer.Option("--option", metavar="KEY=VALUE", help=_method_help())
    ] = None,
    plots: PlotsOption = True,
    gears: GearsOption = "driver",
) -> None:
    """Find the fastest line (or compare every method with --method all)."""
    from lapsim.cli import figures, outputs
    from lapsim.io.run_folder import RunFolder
    from lapsim.optimize.methods import METHOD_NAMES, build_options

    step = read_number("--step-m", step_m, "m")
    margin = read_number("--margin-m", margin_m, "m", zero=True)
    if method != "all" and method not in METHOD_NAMES:
        raise LapsimError(
            f"--method {method!r} is not a method; expected one of {', '.join(METHOD_NAMES)} or all"
        )
    methods = list(METHOD_NAMES) if method == "all" else [method]
    keywords = outputs.parse_options(option or [])
    if keywords and len(methods) > 1:
        raise LapsimError("--option applies to one method: give --method too")
    # checked once, before any work: an unknown key or a bad value is a usage error
    options = build_options(method, keywords, where="--option") if keywords else None
    sets = outputs.parse_sets(set_ or [])
    schedule = read_gears(gears)
    if "gears" in keywords:  # mintime's own option: the schedule its optimal control drives
        if schedule not in ("driver", keywords["gears"]):
            raise LapsimError(
                f"--option gears={keywords['gears']} contradicts --gears {schedule}: give one"
            )
        schedule = str(keywords["gears"])
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        say_when_compiling()
        with RunFolder(out, command="optimize", argv=argv()) as folder:
            status = _optimize_into(
                folder.path, track, car, methods, step, margin, sets, options, drawer, out,
                schedule,
            )  # fmt: skip
            folder.commit(status)
    if status == "interrupted":
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the best line found so far is "
            f"saved in {out} (status interrupted)"
        )


def _optimize_into(
    folder, track, car, methods, step_m, margin_m, sets, options, draw, out, gears="driver"
) -> str:
    """The body of :func:`optimize`: load, run the methods, write into ``folder`` (figures
    drawn by ``draw``, none if ``None``); returns the run's status ("complete" or
    "interrupted"). With ``gears`` "optimal" each method's line is driven on its
    least-time gear schedule (mintime's optimal control drives it in its rounds)."""
    from lapsim.cli import outputs
    from lapsim.io import input_cache
    from lapsim.track.clearance import lateral_limits

    vehicle = input_cache.vehicle(car, overrides=sets)
    trk = input_cache.track(track, step=step_m)
    from lapsim.optimize.api import (
        optimize_line,
    )  # the methods (and their kernels), after the inputs
    from lapsim.optimize.methods import build_options
    from lapsim.optimize.options import OPTION_CLASSES
    from lapsim.optimize.result import LineStatus

    lateral_limits(trk, vehicle, margin_m)  # a car that does not fit fails here, for any method
    if interrupt.requested():
        raise stopped_before("the optimization started", out)
    rows, status = [], "complete"
    for name in methods:
        # a method with a gears option (mintime) drives the schedule itself; another method's
        # line is driven on it afterwards
        own_gears = gears != "driver" and "gears" in OPTION_CLASSES[name].names()
        with outputs.status_line(f"{name}: starting") as spinner:
            result = optimize_line(
                trk,
                vehicle,
                name,
                margin=margin_m,
                progress=outputs.progress_to(spinner, name),
                options=build_options(name, {"gears": gears}, options) if own_gears else options,
            )
        input_cache.keep_packed(vehicle)
        if gears != "driver" and not own_gears:
            result = _on_gears(result, trk, vehicle, gears)
        sub = folder / name if len(methods) > 1 else folder
        summary = outputs.write_line_run(sub, result, trk, draw)
        summary["gears"] = gears
        if result.status == LineStatus.INTERRUPTED or interrupt.requested():
            status = "interrupted"
            if summary["status"] != "interrupted":  # the stop came after the method had ended
                summary["method_status"] = summary["status"]
                summary["status"] = "interrupted"
        outputs.write_json(sub / "summary.json", summary)
        rows.append(summary)
        flag = "" if result.success else f" [{result.status}: {result.message}]"
        shown = f"{out}/{name}" if len(methods) > 1 else out
        typer.echo(
            f"{trk.name} / {vehicle.name} / {name}: lap {result.lap_time:.3f} s ({gears} gears), "
            f"{result.iterations} iterations, {result.solve_time:.2f} s{flag} -> {shown}"
        )
        if status == "interrupted":  # the best line is saved; the remaining methods are skipped
            break
    if len(methods) > 1:
        outputs.write_comparison(rows, folder)
    return status


def _on_gears(result, trk, vehicle, gears):
    """``result`` with its line's lap driven on the ``gears`` schedule."""
    import dataclasses

    from lapsim.simulate.lap import simulate_lap

    lap = simulate_lap(result.path, vehicle, gears=gears, name=trk.name)
    return dataclasses.replace(result, lap=lap)


def tracks() -> None:
    """List the bundled tracks with length, width range and source."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from lapsim.cli import listings

    table = Table(title="bundled tracks")
    for col in ("name", "kind", "layout", "length [m]", "width [m]", "source"):
        table.add_column(escape(col), justify="right" if "[m]" in col else "left")
    for info in listings.tracks():
        table.add_row(
            info["name"],
            info["kind"],
            "closed" if info["closed"] else "open",
            f"{info['length_m']:.0f}",
            f"{info['width_min_m']:.1f}-{info['width_max_m']:.1f}",
            escape(info["source"]),
        )
    Console(width=160).print(table)


def cars(
    show: Annotated[
        str | None,
        typer.Option(
            "--show",
            metavar="NAME|FILE",
            help="Print a car's full resolved file: a bundled name or a TOML file.",
        ),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            metavar="KEY=VALUE",
            help="With --show: override a field (KEY=VALUE with units) before showing it; "
            "repeatable.",
        ),
    ] = None,
) -> None:
    """List the bundled cars, or print one car with every key and unit (--show)."""
    from lapsim.cli import listings
    from lapsim.cli.outputs import parse_sets

    if show is not None:
        shown = None if set_ else listings.car_file(show)
        if shown is None:
            from lapsim.io.vehicle_files import dump_vehicle_toml, load_vehicle

            shown = dump_vehicle_toml(load_vehicle(show, overrides=parse_sets(set_ or [])))
        typer.echo(shown, nl=False)
        return
    if set_:
        raise LapsimError("--set applies to the car given with --show")
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="bundled cars")
    for col in ("name", "mass [kg]", "peak power [kW]", "description"):
        table.add_column(escape(col), justify="right" if "[" in col else "left")
    for info in listings.cars():
        table.add_row(
            info["name"],
            f"{info['mass']:.0f}",
            f"{info['power_peak'] / 1000:.0f}",
            escape(info["description"]),
        )
    Console(width=160).print(table)


def warmup(
    force: Annotated[
        bool, typer.Option("--force", help="Compile again even if the cache is warm already.")
    ] = False,
) -> int:
    """Compile the kernels of the lap simulation and of every method once (numba caches them),
    so that the first run of each is as quick as the next; and keep the listings of 'lapsim
    tracks' and 'lapsim cars'."""
    from lapsim import warmup as warm
    from lapsim.cli import listings

    report, path = warm.run(force=force, notify=lambda text: typer.echo(text, err=True))
    where = f"recorded in {path}" if path else "nowhere writable to record it"
    if report is not None and report.interrupted:
        raise Interrupted(
            f"interrupted ({interrupt.reason()}) while compiling: nothing "
            "recorded; run 'lapsim warmup' again"
        )
    listings.build()
    if report is None:
        typer.echo(f"lapsim's kernels are compiled already ({where}); --force compiles again")
        return 0
    for step in report.failed:
        typer.echo(f"warm-up of {step.name} failed: {step.error}", err=True)
    done = ", ".join(s.name for s in report.steps if not s.error)
    typer.echo(f"compiled in {report.seconds:.1f} s: {done} ({where})")
    return 1 if report.failed else 0


__all__ = ["cars", "optimize", "simulate", "tracks", "warmup"]
