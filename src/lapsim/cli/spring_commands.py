"""The spring-rate study ``lapsim setup springs``; registered on the command line in
:mod:`lapsim.cli.app`.
"""

from __future__ import annotations

from typing import Annotated, Any

import typer

from lapsim import interrupt
from lapsim.cli.options import (
    STUDY_OUT_HELP,
    CarOption,
    OptimizeLineOption,
    PlotsOption,
    SchedulerOption,
    SetOption,
    StepOption,
    StudyGearsOption,
    StudyLineOption,
    TrackOption,
    WorkersOption,
    check_engine_options,
    out_option,
    read_gears,
    read_number,
    study_line_option,
)
from lapsim.cli.running import Interrupted, check_run
from lapsim.cli.study_run import gears_words, line_summary, study_line, study_run, write_study
from lapsim.errors import LapsimError
from lapsim.units import from_si, to_si

#: Most weight distributions and starting guesses.
MAX_ITEMS = 20


def _items(flag: str, text: str, expected: str) -> list[str]:
    """The comma-separated items of ``text``: 1 to :data:`MAX_ITEMS`, none empty."""
    items = [item.strip() for item in text.split(",")]
    if not all(items) or len(items) > MAX_ITEMS:
        raise LapsimError(f"{flag} {text!r}: expected 1 to {MAX_ITEMS} {expected}")
    return items


def _weights(text: str | None) -> list[float] | None:
    """``0.65,0.60,0.55`` or ``65%,60%`` as front shares, or None."""
    if text is None:
        return None
    items = _items("--weight-dist", text, "front weight shares, e.g. 0.65,0.60,0.55")
    values = [to_si(item, "1", where="--weight-dist") for item in items]
    for item, w in zip(items, values, strict=True):
        if not 0.05 <= w <= 0.95:
            raise LapsimError(f"--weight-dist {item!r}: expected a front share of 0.05 to 0.95")
    return values


def _rate_pair(flag: str, text: str, sep: str) -> tuple[float, float]:
    parts = [p.strip() for p in text.split(sep)]
    if len(parts) != 2 or not all(parts):
        example = "100lbf/in,600lbf/in" if sep == "," else "220lbf/in:185lbf/in"
        raise LapsimError(f"{flag} {text!r}: expected two spring rates with units, e.g. {example}")
    a, b = (to_si(p, "N/m", where=flag) for p in parts)
    return a, b


def _bounds(flag: str, text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    lo, hi = _rate_pair(flag, text, ",")
    if not 0.0 < lo < hi:
        raise LapsimError(f"{flag} {text!r}: expected 0 < LO < HI")
    return lo, hi


def _guesses(text: str | None) -> list[tuple[float, float]] | None:
    if text is None:
        return None
    items = _items(
        "--guesses", text, "FRONT:REAR pairs, e.g. 220lbf/in:185lbf/in,400lbf/in:300lbf/in"
    )
    return [_rate_pair("--guesses", item, ":") for item in items]


def setup_springs(
    track: TrackOption,
    car: CarOption,
    out: Annotated[str, out_option(STUDY_OUT_HELP)],
    weight_dist: Annotated[
        str | None,
        typer.Option(
            "--weight-dist",
            metavar="W1,W2,...",
            help="Front weight shares to study (e.g. 0.65,0.60,0.55); default the car's own. "
            "The first one's springs are the answer written to car.toml and lap.csv.",
        ),
    ] = None,
    objective: Annotated[
        str,
        typer.Option(
            "--objective",
            metavar="GOAL",
            help="stiffness: the softest springs (least front + rear rate) off the bump "
            "stops; lap-time: the fastest lap off the bump stops.",
        ),
    ] = "stiffness",
    bounds_front: Annotated[
        str | None,
        typer.Option(
            "--bounds-front",
            metavar="LO,HI",
            help="Front spring rates allowed (e.g. 100lbf/in,600lbf/in); default 0.25 to 3 "
            "times the car's own.",
        ),
    ] = None,
    bounds_rear: Annotated[
        str | None,
        typer.Option("--bounds-rear", metavar="LO,HI", help="Rear spring rates allowed."),
    ] = None,
    guesses: Annotated[
        str | None,
        typer.Option(
            "--guesses",
            metavar="F:R,...",
            help="Starting pairs (e.g. 220lbf/in:185lbf/in,400lbf/in:300lbf/in); default the "
            "car's own and four near the corners of the bounds. Their answers must agree.",
        ),
    ] = None,
    grid: Annotated[
        int,
        typer.Option("--grid", metavar="N", help="Rates per axle of the map of the region."),
    ] = 11,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    line: StudyLineOption = None,
    optimize_line: OptimizeLineOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
    gears: StudyGearsOption = "driver",
) -> None:
    """Front and rear spring rates that keep the suspension off the bump stops."""
    from lapsim.cli import figures, outputs
    from lapsim.studies.springs import OBJECTIVES

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    if objective not in OBJECTIVES:
        raise LapsimError(f"--objective {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if not 2 <= grid <= 101:
        raise LapsimError(f"--grid {grid}: expected 2 to 101")
    check_engine_options(workers, scheduler)
    options: dict[str, Any] = {
        "weights": _weights(weight_dist),
        "objective": objective,
        "bounds": (_bounds("--bounds-front", bounds_front), _bounds("--bounds-rear", bounds_rear)),
        "guesses": _guesses(guesses),
        "grid_points": grid,
        "workers": workers,
        "scheduler": scheduler,
        "gears": read_gears(gears),
    }
    spec = study_line_option(line, optimize_line)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _springs_into(out, track, car, options, spec, step, sets, drawer)


def _rates(front: float, rear: float) -> dict[str, float]:
    from lapsim.studies.springs import rate_fields

    return rate_fields(front, rear, digits=6)


def _weight_summary(study) -> dict[str, Any]:
    own = study.own
    found = study.found
    return {
        "weight_dist_front": study.weight_front,
        "status": study.status,
        "message": study.message,
        "optimum": None if found is None else _rates(found.rate_front, found.rate_rear),
        "lap_time_s": None if found is None else found.lap_time,
        "bump_left_front_m": None if found is None else found.bump_left_front,
        "bump_left_rear_m": None if found is None else found.bump_left_rear,
        "own": {
            "lap_time_s": own.lap_time,
            "bump_left_front_m": own.bump_left_front,
            "bump_left_rear_m": own.bump_left_rear,
            "bottoms_out": bool(own.ran and own.margin < 0.0),
        },
        "feasible_grid_points": sum(e.feasible for e in study.grid),
        "grid_points": len(study.grid),
        "guesses": [
            {
                "guess": _rates(*g.guess),
                "found": _rates(g.found.rate_front, g.found.rate_rear),
                "lap_time_s": g.found.lap_time,
                "feasible": g.found.feasible,
                "laps": g.laps,
                "search": g.message,
            }
            for g in study.guesses
        ],
    }


def _springs_into(out, track, car, options, spec, step, sets, drawer):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from lapsim.cli import outputs
    from lapsim.studies.springs import rate, study_springs

    with study_run(out, "setup springs", track, car, sets, step, spec) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        line = study_line(trk, vehicle, spec, line_data)
        columns = (BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
        with Progress("setup springs", *columns, transient=True) as bar:
            task = bar.add_task("laps", total=None)
            result = study_springs(
                trk,
                vehicle,
                line=line,
                progress=lambda done, total: bar.update(task, completed=done, total=total),
                stop=interrupt.requested,
                **options,
            )
        interrupted = write_study(
            folder, drawer, result, ("plot_springs", "springs.png"), trk, True
        )
        if drawer is not None and result.lap.suspension is not None:
            words = f"{line.headline} {gears_words(result.gears)}"
            drawer.draw("plot_travel", folder.path / "travel.png", result.lap, None, words)
            drawer.wait()
        first = result.weights[0]
        found = first.found
        optimum = None
        if found is not None:
            optimum = {**_rates(found.rate_front, found.rate_rear)}
            optimum["weight_dist_front"] = first.weight_front
        s = vehicle.suspension
        travel = result.baseline.suspension
        assert s is not None and travel is not None
        status = "interrupted" if interrupted else result.status
        summary = {
            "command": "setup springs",
            "track": trk.name,
            "car": vehicle.name,
            **line_summary(line),
            "gears": result.gears,
            "step_m": float(trk.step),
            "objective": result.objective,
            "optimum": optimum,
            "baseline": {
                **_rates(s.spring_rate_front, s.spring_rate_rear),
                "weight_dist_front": vehicle.chassis.weight_dist_front,
                "bottoms_out": bool(min(travel.margins()) < 0.0),
            },
            "bump_travel_m": s.bump_travel,
            "bounds_lbf_per_in": {
                "front": [round(from_si(b, "lbf/in"), 6) for b in result.bounds[0]],
                "rear": [round(from_si(b, "lbf/in"), 6) for b in result.bounds[1]],
            },
            "weights": [_weight_summary(w) for w in result.weights],
            "lap_time_s": result.lap.lap_time,
            "baseline_lap_time_s": result.baseline.lap_time,
            "lap_schedule": result.schedule,
            "evaluations": len(result.evaluations),
            "success": not interrupted and status not in ("infeasible",),
            "status": status,
            "message": result.message,
        }
        outputs.write_json(folder.path / "summary.json", summary)
        folder.commit(status)
    found_text = (
        f"{first.status}, no rates found"
        if found is None
        else (
            f"{rate(found.rate_front)} front, {rate(found.rate_rear)} rear, {found.lap_time:.3f} s"
        )
    )
    typer.echo(
        f"{trk.name} / {vehicle.name} {line.headline} {gears_words(result.gears)}, "
        f"{first.weight_front:.0%} front: "
        f"{found_text}; the car "
        f"as it is {result.baseline.lap_time:.3f} s ({len(result.evaluations)} laps) -> {out}"
    )
    for w in result.weights:
        typer.echo(f"  {w.weight_front:.0%} front: {w.status}: {w.message}")
    if interrupted:
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the best springs so far are saved in {out}"
        )


__all__ = ["setup_springs"]
