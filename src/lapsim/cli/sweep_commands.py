"""The design-sweep command ``lapsim sweep``; registered on the command line in
:mod:`lapsim.cli.app`.
"""

from __future__ import annotations

from typing import Annotated, NamedTuple

import typer

from lapsim import interrupt
from lapsim.cli.options import (
    CarOption,
    PlotsOption,
    ReoptimizeLineOption,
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
from lapsim.cli.study_run import gears_words, line_summary, study_line, study_run, write_line
from lapsim.errors import LapsimError

SWEEP_PARAM_HELP = (
    "A car field and its range, PATH=START:STOP:STEP with units (tire.pressure=17psi:35psi:"
    "1psi, mass=1400kg:1600kg:50kg); a scale takes bare factors (engine.power=0.9:1.1:0.05). "
    "Repeatable: one gives a line, two a grid; more need --samples."
)
#: Most --param items.
MAX_AXES = 20


def sweep(
    track: TrackOption,
    car: CarOption,
    out: Annotated[
        str, out_option("Folder for sweep.csv, sweep-state.json, line.csv, summary.json, the plot.")
    ],
    param: Annotated[
        list[str],
        typer.Option("--param", "-p", metavar="PATH=START:STOP:STEP", help=SWEEP_PARAM_HELP),
    ],
    samples: Annotated[
        int | None,
        typer.Option(
            "--samples",
            metavar="N",
            help="N points of a Latin hypercube over the ranges instead of a grid.",
        ),
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", metavar="S", help="Seed of the Latin hypercube.")
    ] = 0,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Continue the sweep that was interrupted or killed in --out: only the points "
            "it has not run are run. The options must be those it was started with. Without an "
            "earlier sweep there, every point runs.",
        ),
    ] = False,
    line: StudyLineOption = None,
    reoptimize_line: ReoptimizeLineOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
    gears: StudyGearsOption = "driver",
) -> None:
    """The lap over a grid or a Latin hypercube of car parameters."""
    from lapsim.cli import figures, outputs
    from lapsim.studies.sweep import parse_axis, plan

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    if len(param) > MAX_AXES:
        raise LapsimError(f"--param is given {len(param)} times; at most {MAX_AXES}")
    check_engine_options(workers, scheduler)
    axes = [parse_axis(item) for item in param]
    points = plan(axes, samples, seed)
    spec = study_line_option(line, reoptimize_line=reoptimize_line)
    own = read_gears(gears)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _sweep_into(
            out,
            track,
            car,
            axes,
            points,
            _Design(samples, seed, workers, scheduler, resume, own),
            spec,
            reoptimize_line,
            step,
            sets,
            drawer,
        )


class _Design(NamedTuple):
    """How the points were made and where they run."""

    samples: int | None
    seed: int
    workers: int | None
    scheduler: str | None
    resume: bool
    gears: str  # each point's own schedule


def _sweep_into(out, track, car, axes, points, design, spec, reoptimize, step, sets, drawer):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from lapsim.cli import outputs
    from lapsim.io.csv_table import write_csv
    from lapsim.studies.sweep import ROW_FIGURES, ROW_STATE, run_sweep
    from lapsim.studies.sweep_state import (
        STATE_FILE,
        StateWriter,
        line_record,
        plan_record,
        read_state,
    )

    resume = STATE_FILE if design.resume else None
    with study_run(out, "sweep", track, car, sets, step, spec, resume) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        line = None if spec is None else _line(folder, trk, vehicle, spec, line_data)
        plan = plan_record(
            axes=axes,
            points=points,
            samples=design.samples,
            seed=design.seed,
            track=trk,
            vehicle=vehicle,
            line=line,
            reoptimize=reoptimize,
            gears=design.gears,
        )
        earlier: dict[int, dict] = {}
        shared = None
        if design.resume and folder.earlier is None:
            typer.echo(f"--resume: no earlier sweep in {out}; every point runs", err=True)
        elif folder.earlier is not None:
            columns = ["point", *[a.column for a in axes], *ROW_FIGURES, *ROW_STATE]
            earlier, shared = read_state(folder.earlier, plan, columns, out)
        state = StateWriter(folder.path / STATE_FILE, plan, earlier, shared, line_record(line))
        state.save()  # the plan (and the rows carried over) before any point runs
        write_line(folder, line, trk)
        bars = (BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
        with Progress("{task.description}", *bars, transient=True) as bar:
            task = bar.add_task("sweep", total=len(points))

            def round_done(progress: dict, rows: dict) -> None:
                state.shared(progress, rows)
                bar.update(task, description=f"sharing schedules, round {progress['rounds'] + 1}")

            result = run_sweep(
                trk,
                vehicle,
                axes,
                points,
                line=line,
                reoptimize=reoptimize,
                workers=design.workers,
                scheduler=design.scheduler,
                design="latin hypercube" if design.samples is not None else "grid",
                progress=lambda done, total: bar.update(task, completed=done, total=total),
                stop=interrupt.requested,
                earlier=earlier,
                on_row=state.add,
                shared=shared,
                on_round=round_done,
                gears=design.gears,
            )
        state.save()
        write_csv(folder.path / "sweep.csv", result.table())
        if drawer is not None and result.done:
            drawer.draw("plot_sweep", folder.path / "sweep.png", result)
            drawer.wait()
        interrupted = result.status == "interrupted" or interrupt.requested()
        lost = result.message  # the cluster went away
        best = result.best()
        failed = result.failed
        first = f" (first: point {failed[0]['point']}: {failed[0]['message']})" if failed else ""
        summary = {
            "command": "sweep",
            "track": trk.name,
            "car": vehicle.name,
            **line_summary(line, reoptimize),
            "gears": design.gears,
            "step_m": float(trk.step),
            "params": [{"param": a.param.path, "column": a.column, "range": a.text} for a in axes],
            "design": result.design,
            "points": len(points),
            "points_run": len(result.done),
            "points_failed": len(failed),
            "optimum": None if best is None else {a.column: best[a.column] for a in axes},
            "lap_time_s": None if best is None else best["lap_time_s"],
            "schedule": None if best is None else best["schedule"],
            "baseline_lap_time_s": result.baseline_lap_time,
            "schedules_shared": result.sharing,
            "sensitivities": result.sensitivities(),
            "success": not interrupted and best is not None,
            "status": "interrupted" if interrupted else "complete",
            "message": (
                f"interrupted{': ' + lost if lost else ''}: {len(result.done)} of {len(points)} "
                "points run and saved"
                if interrupted
                else f"{len(result.done)} points, {len(failed)} failed{first}"
            ),
        }
        outputs.write_json(folder.path / "summary.json", summary)
        folder.commit(summary["status"])
    if best is not None:
        at = ", ".join(f"{a.column} = {best[a.column]:.6g}" for a in axes)
        typer.echo(f"best: {best['lap_time_s']:.3f} s at {at} (schedule: {best['schedule']})")
    carried = f", {len(earlier)} of them from the earlier run" if earlier else ""
    shared_text = ""
    if result.sharing:
        shared_text = (
            f"; schedules shared in {result.sharing['rounds']} rounds, "
            f"{result.sharing['laps_per_point']:.2f} laps a point"
        )
    typer.echo(
        f"{trk.name} / {vehicle.name} {result.line_headline} {gears_words(design.gears)}: "
        f"{len(result.done)} of "
        f"{len(points)} points ({len(failed)} failed{carried}){shared_text}, car as it is "
        f"{result.baseline_lap_time:.3f} s -> {out}"
    )
    if lost:
        raise LapsimError(
            f"{lost}: the {len(result.done)} points run are saved in {out}; --resume runs the rest"
        )
    if interrupted:
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the {len(result.done)} points run are saved "
            f"in {out}; --resume runs the rest"
        )


def _line(folder, trk, vehicle, spec: str, line_data):
    """The line the sweep drives: the one an earlier sweep in the folder optimized, when it
    is taken up with ``--resume`` and asked the same (its plan check then says whether it
    is the same sweep), else :func:`~lapsim.cli.study_run.study_line`."""
    from lapsim.studies.line import restored
    from lapsim.studies.sweep_state import earlier_line

    saved = earlier_line(folder.earlier) if folder.earlier is not None else None
    if (
        saved is not None
        and line_data is None
        and saved.get("name") == spec
        and len(saved["lambda"]) == len(trk.x)
    ):
        return restored(trk, saved)
    return study_line(trk, vehicle, spec, line_data)


__all__ = ["sweep"]
