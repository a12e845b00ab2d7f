"""The study commands ``lapsim sensitivity``, ``lapsim setup shifts`` and ``lapsim setup
gearing``; registered on the command line in :mod:`lapsim.cli.app`.
"""

from __future__ import annotations

from typing import Annotated

import typer

from lapsim import interrupt
from lapsim.cli.options import (
    GEARING_GEARS,
    STUDY_OUT_HELP,
    CarOption,
    OptimizeLineOption,
    PlotsOption,
    ReoptimizeLineOption,
    SetOption,
    StepOption,
    StudyGearsOption,
    StudyLineOption,
    TrackOption,
    out_option,
    read_gears,
    read_number,
    study_line_option,
)
from lapsim.cli.running import Interrupted, check_run, stopped_before
from lapsim.cli.study_run import (
    gears_words,
    line_summary,
    study_line,
    study_run,
    write_line,
    write_study,
)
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
            "Folder for sensitivity.csv, evaluations.csv, line.csv, summary.json and the "
            "tornado plot."
        ),
    ],
    param: Annotated[
        list[str] | None, typer.Option("--param", "-p", metavar="PATH=STEP", help=PARAM_HELP)
    ] = None,
    line: StudyLineOption = None,
    reoptimize_line: ReoptimizeLineOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
    gears: StudyGearsOption = "driver",
) -> None:
    """What one step of each car parameter is worth in lap time (central differences)."""
    from lapsim.cli import figures, outputs
    from lapsim.studies.sensitivity import parse_steps

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    if param and len(param) > MAX_PARAMS:
        raise LapsimError(f"--param is given {len(param)} times; at most {MAX_PARAMS}")
    steps = parse_steps(param) if param else None  # None: the default set
    spec = study_line_option(line, reoptimize_line=reoptimize_line)
    own = read_gears(gears)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _sensitivity_into(out, track, car, steps, spec, reoptimize_line, step, sets, drawer, own)


def _sensitivity_into(out, track, car, steps, spec, reoptimize, step, sets, drawer, gears) -> None:
    from rich.console import Console

    from lapsim.cli import outputs
    from lapsim.io.csv_table import write_csv
    from lapsim.studies.sensitivity import sensitivity as study

    with study_run(out, "sensitivity", track, car, sets, step, spec) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        console = Console(stderr=True)
        with console.status("sensitivity: the line", spinner="dots") as spinner:
            line = None if spec is None else study_line(trk, vehicle, spec, line_data, spinner)
            result = study(
                trk,
                vehicle,
                steps,
                line=line,
                reoptimize=reoptimize,
                progress=lambda text: spinner.update(f"sensitivity: {text}"),
                gears=gears,
            )
        if interrupt.requested():
            raise stopped_before("the table was complete", out)
        write_line(folder, line, trk)
        write_csv(folder.path / "sensitivity.csv", result.table())
        ev = result.evaluations
        write_csv(
            folder.path / "evaluations.csv",
            {
                "param": [e["param"] or "(car as it is)" for e in ev],
                "value": [e["value"] for e in ev],
                "lap_time_s": [e["lap_time_s"] for e in ev],
                "own_schedule_lap_time_s": [e["own_schedule_lap_time_s"] for e in ev],
                "schedule": [e["schedule"] for e in ev],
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
            **line_summary(line, reoptimize),
            "gears": gears,
            "step_m": float(trk.step),
            "lap_time_s": result.lap_time,
            "baseline_lap_time_s": result.lap_time,
            "schedule": result.schedule,
            "own_schedule_lap_time_s": result.own_schedule_lap_time,
            "schedules_shared": {
                "laps": result.laps,
                "rounds": result.rounds,
                "refused": result.refused,
            },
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
                    "schedule_minus": r.schedules[0],
                    "schedule_plus": r.schedules[1],
                }
                for r in result.rows
            ],
            "not_smooth": rough,
            "not_evaluated": missing,
            "success": True,
            "status": "complete",
            "message": "; ".join(
                [f"not smooth (a kink, not a slope): {', '.join(rough)}"] * bool(rough)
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
        f"{result.track} / {result.vehicle} {result.line_headline} {gears_words(gears)}: base lap "
        f"{result.lap_time:.3f} s, {result.laps} laps (gear schedules shared) -> {out}"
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
    gears: Annotated[
        str,
        typer.Option(
            "--gears",
            metavar="driver|optimal",
            help="The baseline the time gained is measured against: the driver model's gears "
            "(default) or the least-time schedule of the exact dynamic programme (the global "
            "search starts from it either way).",
        ),
    ] = "driver",
) -> None:
    """Shift points for the least lap time: where to shift, and what each shift is worth."""
    from lapsim.cli import figures, outputs
    from lapsim.studies.shifts import METHODS

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    if method not in METHODS:
        raise LapsimError(f"--method {method!r}: expected one of {', '.join(METHODS)}")
    spec = study_line_option(line, optimize_line)
    own = read_gears(gears)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _shifts_into(out, track, car, method, spec, step, sets, drawer, own)


def _shifts_into(out, track, car, method, spec, step, sets, drawer, gears) -> None:
    from rich.console import Console

    from lapsim.cli import outputs
    from lapsim.io.csv_table import write_csv
    from lapsim.studies.shifts import optimize_shifts

    with study_run(out, "setup shifts", track, car, sets, step, spec) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        console = Console(stderr=True)
        with console.status("setup shifts: starting", spinner="dots") as spinner:
            line = study_line(trk, vehicle, spec, line_data, spinner)
            result = optimize_shifts(
                trk,
                vehicle,
                method=method,
                line=line,
                progress=lambda info: spinner.update(
                    f"setup shifts: {info['method']} search, sweep {info['sweep']}, shift "
                    f"{info['shift']}, lap {info['lap_time']:.3f} s"
                ),
                stop=interrupt.requested,
                gears=gears,
            )
        write_csv(folder.path / "shifts.csv", result.table())
        ev = result.evaluations
        interrupted = write_study(
            folder, drawer, result, ("plot_shift_gains", "shift_gains.png"), trk
        )
        status = "interrupted" if interrupted else "complete"
        locations = [s.location for s in result.shifts]
        summary = {
            "command": "setup shifts",
            "track": trk.name,
            "car": vehicle.name,
            **line_summary(line),
            "gears": gears,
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
                f"faster than the {_BASELINES[gears]}"
            ),
        }
        outputs.write_json(folder.path / "summary.json", summary)
        folder.commit(status)
    typer.echo(
        f"{trk.name} / {vehicle.name} {line.headline} {gears_words(gears)}: "
        f"{result.baseline.lap_time:.3f} s -> "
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
    gears: Annotated[
        str,
        typer.Option(
            "--gears",
            metavar="heuristic|optimal|driver",
            help="Each candidate's own gear schedule: heuristic (default: the quick two-label "
            "programme's), optimal (the least-time schedule of the exact dynamic programme; "
            "slower per candidate) or driver (the driver model's); shared with the car as "
            "it is's, the fastest counting.",
        ),
    ] = "heuristic",
    schedule: Annotated[
        str | None,
        typer.Option("--schedule", metavar="GEARS", hidden=True, help="Renamed --gears."),
    ] = None,
    line: StudyLineOption = None,
    optimize_line: OptimizeLineOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
) -> None:
    """Final drive (and, with --ratios, every gear ratio) for the least lap time."""
    from lapsim.cli import figures, outputs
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
    if schedule is not None:
        raise LapsimError(_renamed_schedule(schedule))
    own = read_gears(gears, GEARING_GEARS)
    spec = study_line_option(line, optimize_line)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _gearing_into(out, track, car, ratios, share, top, own, spec, step, sets, drawer)


def _gearing_into(out, track, car, ratios, share, top, gears, spec, step, sets, drawer) -> None:
    from rich.console import Console

    from lapsim.cli import outputs
    from lapsim.studies.gearing import optimize_gearing

    with study_run(out, "setup gearing", track, car, sets, step, spec) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        console = Console(stderr=True)
        with console.status("setup gearing: starting", spinner="dots") as spinner:
            line = study_line(trk, vehicle, spec, line_data, spinner)
            result = optimize_gearing(
                trk,
                vehicle,
                ratios=ratios,
                bounds=share,
                min_top_speed=top,
                gears=gears,
                line=line,
                progress=lambda info: spinner.update(
                    f"setup gearing: {info['evaluations']} laps, best {info['lap_time']:.3f} s"
                ),
                stop=interrupt.requested,
            )
        ev = result.evaluations
        interrupted = write_study(
            folder, drawer, result, ("plot_gearing", "gearing.png"), trk, True
        )
        status = "interrupted" if interrupted else "complete"
        summary = {
            "command": "setup gearing",
            "track": trk.name,
            "car": vehicle.name,
            **line_summary(line),
            "step_m": float(trk.step),
            "gears": gears,
            "lap_schedule": result.schedule,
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
        f"{trk.name} / {vehicle.name} {line.headline} {gears_words(gears)}: final drive "
        f"{result.baseline_final_drive:.3f} -> "
        f"{result.final_drive:.3f}, gears {ratios_text}; {result.baseline.lap_time:.3f} s -> "
        f"{result.lap.lap_time:.3f} s ({len(ev)} laps) -> {out}"
    )
    if interrupted:
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the best gearing so far is saved in {out}"
        )


#: What ``setup shifts`` measures the time gained against, per ``--gears``.
_BASELINES = {"driver": "driver model's gears", "optimal": "least-time schedule"}


def _renamed_schedule(value: str) -> str:
    """The error of the gearing study's old ``--schedule`` option: what to give instead
    (its ``optimal`` was the two-label heuristic, not the exact programme ``--gears
    optimal`` runs)."""
    instead = {"optimal": "heuristic", "driver": "driver"}.get(value)
    if instead is None:
        return f"--schedule {value!r}: the option is now --gears, one of {', '.join(GEARING_GEARS)}"
    return (
        f"--schedule {value} is now --gears {instead}"
        + (
            " (the quick two-label schedule; --gears optimal is the exact least-time schedule)"
            if value == "optimal"
            else ""
        )
        + ": give that instead"
    )


__all__ = ["sensitivity", "setup_gearing", "setup_shifts"]
