"""The study commands ``lapsim sensitivity``, ``lapsim setup shifts`` and ``lapsim setup
gearing``; registered on the command line in :mod:`lapsim.cli.app`.
"""

from __future__ import annotations

from typing import Annotated

import typer

from lapsim import interrupt
from lapsim.cli.options import (
    STUDY_OUT_HELP,
    CarOption,
    OptimizeLineOption,
    PlotsOption,
    ReoptimizeLineOption,
    SetOption,
    StepOption,
    StudyLineOption,
    TrackOption,
    check_line_options,
    line_option,
    out_option,
    read_number,
)
from lapsim.cli.running import Interrupted, check_run, stopped_before
from lapsim.cli.study_run import study_line, study_run, write_study
from lapsim.errors import LapsimError

PARAM_HELP = (
    "A car field and its step, PATH=STEP: an absolute step with units (engine.rev_limit="
    "+100rpm, mass=-5kg) or a relative one (engine.throttle_time_constant=-10%); also the "
    "scales engine.power, engine.response (every torque build-up time constant) and "
    "tire.friction (in %). Repeatable; default: rev limit, throttle response, shift time, "
    "mass, power, drag area, lift area, friction, CG height, final drive."
)
#: Most --param items.
MAX_PARAMS = 100


def sensitivity(
    track: TrackOption,
    car: CarOption,
    out: Annotated[
        str,
        out_option(
            "Folder for sensitivity.csv, evaluations.csv, summary.json and the tornado plot."
        ),
    ],
    param: Annotated[
        list[str] | None, typer.Option("--param", "-p", metavar="PATH=STEP", help=PARAM_HELP)
    ] = None,
    line: Annotated[
        str | None,
        line_option(
            "Line to drive (a line.csv of 'lapsim optimize' or x_m,y_m points); default "
            "the track's reference line."
        ),
    ] = None,
    reoptimize_line: ReoptimizeLineOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
) -> None:
    """What one step of each car parameter is worth in lap time (central differences)."""
    from lapsim.cli import figures, outputs
    from lapsim.studies.sensitivity import parse_steps

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    if param and len(param) > MAX_PARAMS:
        raise LapsimError(f"--param is given {len(param)} times; at most {MAX_PARAMS}")
    steps = parse_steps(param) if param else None  # None: the default set
    check_line_options(line, reoptimize_line, "--reoptimize-line")
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _sensitivity_into(out, track, car, steps, line, reoptimize_line, step, sets, drawer)


def _sensitivity_into(out, track, car, steps, line, reoptimize, step, sets, drawer) -> None:
    from rich.console import Console

    from lapsim.cli import outputs
    from lapsim.io.csv_table import write_csv
    from lapsim.studies.sensitivity import sensitivity as study

    with study_run(out, "sensitivity", track, car, sets, step, line) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        line_arg = outputs.line_for(line_data, line, trk)
        console = Console(stderr=True)
        with console.status("sensitivity: base lap", spinner="dots") as spinner:
            result = study(
                trk,
                vehicle,
                steps,
                line=line_arg,
                line_label=line,
                reoptimize=reoptimize,
                progress=lambda text: spinner.update(f"sensitivity: {text}"),
            )
        if interrupt.requested():
            raise stopped_before("the table was complete", out)
        write_csv(folder.path / "sensitivity.csv", result.table())
        ev = result.evaluations
        write_csv(
            folder.path / "evaluations.csv",
            {
                "param": [e["param"] or "(car as it is)" for e in ev],
                "value": [e["value"] for e in ev],
                "lap_time_s": [e["lap_time_s"] for e in ev],
                "gear_changes": [e["shifts"] for e in ev],
            },
        )
        if drawer is not None:
            drawer.draw("plot_tornado", folder.path / "tornado.png", result)
            drawer.wait()
        import math

        missing = [r.param for r in result.rows if math.isnan(r.sensitivity)]
        rough = [r.param for r in result.rows if not r.smooth and r.param not in missing]
        summary = {
            "command": "sensitivity",
            "track": result.track,
            "car": result.vehicle,
            "line": result.line,
            "step_m": float(trk.step),
            "lap_time_s": result.lap_time,
            "baseline_lap_time_s": result.lap_time,
            "evaluations": len(ev),
            "sensitivities": [
                {
                    "param": r.param,
                    "step": r.step,
                    "value_minus": r.shown_minus,
                    "value_plus": r.shown_plus,
                    "lap_time_minus_s": r.lap_time_minus,
                    "lap_time_plus_s": r.lap_time_plus,
                    "sensitivity_s_per_step": r.sensitivity,
                    "smooth": r.smooth,
                    "note": r.note,
                }
                for r in result.rows
            ],
            "not_smooth": rough,
            "not_evaluated": missing,
            "success": True,
            "status": "complete",
            "message": "; ".join(
                [f"not smooth (a jump, not a slope): {', '.join(rough)}"] * bool(rough)
                + [f"not evaluated (see the notes): {', '.join(missing)}"] * bool(missing)
            )
            or "all smooth",
        }
        outputs.write_json(folder.path / "summary.json", summary)
        folder.commit("complete")
    for r in sorted(
        result.rows, key=lambda r: -abs(r.sensitivity) if r.sensitivity == r.sensitivity else 0
    ):
        if r.param in missing:
            typer.echo(f"{r.param:32s} {r.step:>10s}  {r.note}")
            continue
        flag = "" if r.smooth else "  (not smooth)"
        typer.echo(f"{r.param:32s} {r.step:>10s}  {r.sensitivity:+8.3f} s/lap{flag}")
    typer.echo(
        f"{result.track} / {result.vehicle}: base lap {result.lap_time:.3f} s, "
        f"{len(ev)} laps -> {out}"
    )


def setup_shifts(
    track: TrackOption,
    car: CarOption,
    out: Annotated[
        str,
        out_option("Folder for shifts.csv, lap.csv, evaluations.csv, summary.json and the plots."),
    ],
    method: Annotated[
        str,
        typer.Option(
            "--method",
            metavar="local|global|both",
            help="local: move each shift of the driver model's gears while the lap gets "
            "faster (the report's search); global: the same from a dynamic programme's "
            "schedule; both (default): the faster of the two.",
        ),
    ] = "both",
    line: StudyLineOption = None,
    optimize_line: OptimizeLineOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
) -> None:
    """Shift points for the least lap time: where to shift, and what each shift is worth."""
    from lapsim.cli import figures, outputs
    from lapsim.studies.shifts import METHODS

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    if method not in METHODS:
        raise LapsimError(f"--method {method!r}: expected one of {', '.join(METHODS)}")
    check_line_options(line, optimize_line)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _shifts_into(out, track, car, method, line, optimize_line, step, sets, drawer)


def _shifts_into(out, track, car, method, line, optimize_line, step, sets, drawer) -> None:
    from rich.console import Console

    from lapsim.cli import outputs
    from lapsim.io.csv_table import write_csv
    from lapsim.studies.shifts import optimize_shifts

    with study_run(out, "setup shifts", track, car, sets, step, line) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        console = Console(stderr=True)
        with console.status("setup shifts: starting", spinner="dots") as spinner:
            line_arg, line_name = study_line(trk, vehicle, line, optimize_line, line_data)
            result = optimize_shifts(
                trk,
                vehicle,
                method=method,
                line=line_arg,
                line_label=line,
                progress=lambda info: spinner.update(
                    f"setup shifts: {info['method']} search, sweep {info['sweep']}, shift "
                    f"{info['shift']}, lap {info['lap_time']:.3f} s"
                ),
                stop=interrupt.requested,
            )
        write_csv(folder.path / "shifts.csv", result.table())
        ev = result.evaluations
        interrupted = write_study(folder, drawer, result, ("plot_shift_gains", "shift_gains.png"))
        status = "interrupted" if interrupted else "complete"
        locations = [s.location for s in result.shifts]
        summary = {
            "command": "setup shifts",
            "track": trk.name,
            "car": vehicle.name,
            "line": line_name,
            "step_m": float(trk.step),
            "optimum": {
                "shift_points_m": locations,
                "shift_gears": [[s.from_gear, s.to_gear] for s in result.shifts],
            },
            "lap_time_s": result.lap.lap_time,
            "baseline_lap_time_s": result.baseline.lap_time,
            "time_gained_s": result.time_gained,
            "method": result.method,
            "candidates_lap_time_s": result.candidates,
            "shifts": len(result.shifts),
            "baseline_shifts": int((result.baseline.gear[1:] != result.baseline.gear[:-1]).sum()),
            "sweeps": result.sweeps,
            "evaluations": len(ev),
            "success": not interrupted,
            "status": status,
            "message": (
                "interrupted: the best schedule so far is saved"
                if interrupted
                else f"{result.method} search {result.status}: {result.time_gained:.3f} s "
                f"faster than the driver model's gears"
            ),
        }
        outputs.write_json(folder.path / "summary.json", summary)
        folder.commit(status)
    typer.echo(
        f"{trk.name} / {vehicle.name}: {result.baseline.lap_time:.3f} s -> "
        f"{result.lap.lap_time:.3f} s ({result.time_gained:+.3f} s gained, {result.method} "
        f"search, {len(result.shifts)} shifts, {len(ev)} laps) -> {out}"
    )
    if interrupted:
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the best schedule so far is saved in {out}"
        )


def setup_gearing(
    track: TrackOption,
    car: CarOption,
    out: Annotated[str, out_option(STUDY_OUT_HELP)],
    ratios: Annotated[
        bool,
        typer.Option("--ratios/--final-drive", help="Every gear ratio too, or the final drive."),
    ] = False,
    bounds: Annotated[
        str,
        typer.Option(
            "--bounds", metavar="PERCENT", help="Each ratio within this share of the car's own."
        ),
    ] = "30%",
    min_top_speed: Annotated[
        str | None,
        typer.Option(
            "--min-top-speed",
            metavar="SPEED",
            help="Road speed at the rev limit in top gear at least this (e.g. 250km/h).",
        ),
    ] = None,
    schedule: Annotated[
        str,
        typer.Option(
            "--schedule",
            metavar="optimal|driver",
            help="The gears each candidate is driven in: the shift study's schedule "
            "(default) or the driver model's.",
        ),
    ] = "optimal",
    line: StudyLineOption = None,
    optimize_line: OptimizeLineOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
) -> None:
    """Final drive (and, with --ratios, every gear ratio) for the least lap time."""
    from lapsim.cli import figures, outputs
    from lapsim.studies.gearing import SCHEDULES
    from lapsim.units import to_si

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    text = bounds.strip()
    digits = text[:-1] if text.endswith("%") else text
    try:
        share = float(digits) / (100.0 if text.endswith("%") else 1.0)
    except ValueError:
        share = float("nan")
    if not 0.0 < share < 0.9:
        raise LapsimError(
            f"--bounds must be a share such as 30%, above 0 and below 90%, got {bounds!r}"
        )
    top = None
    if min_top_speed is not None:
        top = to_si(min_top_speed, "m/s", where="--min-top-speed")
        if not top > 0.0:
            raise LapsimError(f"--min-top-speed must be a speed > 0, got {min_top_speed!r}")
    if schedule not in SCHEDULES:
        raise LapsimError(f"--schedule {schedule!r}: expected one of {', '.join(SCHEDULES)}")
    check_line_options(line, optimize_line)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _gearing_into(
            out, track, car, ratios, share, top, schedule, line, optimize_line, step, sets, drawer
        )


def _gearing_into(
    out, track, car, ratios, share, top, schedule, line, optimize_line, step, sets, drawer
) -> None:
    from rich.console import Console

    from lapsim.cli import outputs
    from lapsim.studies.gearing import optimize_gearing

    with study_run(out, "setup gearing", track, car, sets, step, line) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        console = Console(stderr=True)
        with console.status("setup gearing: starting", spinner="dots") as spinner:
            line_arg, line_name = study_line(trk, vehicle, line, optimize_line, line_data)
            result = optimize_gearing(
                trk,
                vehicle,
                ratios=ratios,
                bounds=share,
                min_top_speed=top,
                schedule=schedule,
                line=line_arg,
                line_label=line,
                progress=lambda info: spinner.update(
                    f"setup gearing: {info['evaluations']} laps, best {info['lap_time']:.3f} s"
                ),
                stop=interrupt.requested,
            )
        ev = result.evaluations
        interrupted = write_study(folder, drawer, result, ("plot_gearing", "gearing.png"), True)
        status = "interrupted" if interrupted else "complete"
        summary = {
            "command": "setup gearing",
            "track": trk.name,
            "car": vehicle.name,
            "line": line_name,
            "step_m": float(trk.step),
            "schedule": schedule,
            "optimum": {"final_drive": result.final_drive, "gear_ratios": list(result.gear_ratios)},
            "baseline": {
                "final_drive": result.baseline_final_drive,
                "gear_ratios": list(result.baseline_gear_ratios),
            },
            "top_speed_mps": result.vehicle.top_speed,
            "lap_time_s": result.lap.lap_time,
            "baseline_lap_time_s": result.baseline.lap_time,
            "time_gained_s": result.time_gained,
            "evaluations": len(ev),
            "success": not interrupted,
            "status": status,
            "message": (
                "interrupted: the best gearing so far is saved"
                if interrupted
                else f"{'every ratio' if ratios else 'final drive'} search converged: "
                f"{result.time_gained:.3f} s faster than the car's own gearing"
            ),
        }
        outputs.write_json(folder.path / "summary.json", summary)
        folder.commit(status)
    ratios_text = ", ".join(f"{g:.3f}" for g in result.gear_ratios)
    typer.echo(
        f"{trk.name} / {vehicle.name}: final drive {result.baseline_final_drive:.3f} -> "
        f"{result.final_drive:.3f}, gears {ratios_text}; {result.baseline.lap_time:.3f} s -> "
        f"{result.lap.lap_time:.3f} s ({len(ev)} laps) -> {out}"
    )
    if interrupted:
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the best gearing so far is saved in {out}"
        )


__all__ = ["sensitivity", "setup_gearing", "setup_shifts"]
