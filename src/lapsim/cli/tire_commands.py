"""The tyre commands ``lapsim setup tire-pressure`` and ``lapsim fit-tire``; registered on
the command line in :mod:`lapsim.cli.app`.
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
from lapsim.units import from_si

#: Most starting guesses.
MAX_GUESSES = 20


def _pressures(flag: str, text: str | None, count: int | None = None) -> list[float] | None:
    """Comma-separated pressures with units (``17psi,26psi,35psi``) [Pa], or None."""
    from lapsim.units import to_si

    if text is None:
        return None
    items = [item.strip() for item in text.split(",")]
    if not all(items):
        raise LapsimError(f"{flag} {text!r}: expected pressures with units, e.g. 17psi,26psi")
    if count is not None and len(items) != count:
        raise LapsimError(f"{flag} {text!r}: expected {count} pressures, e.g. 20psi,33psi")
    if len(items) > MAX_GUESSES:
        raise LapsimError(f"{flag}: {len(items)} pressures; at most {MAX_GUESSES}")
    return [to_si(item, "Pa", where=flag) for item in items]


Guess = float | tuple[float, float]


def _guesses(text: str | None) -> list[Guess] | None:
    """``--guesses``: pressures (``17psi,26psi``), and for a car with per-axle pressures also
    FRONT:REAR pairs (``30psi:26psi``) [Pa]; or None."""
    from lapsim.units import to_si

    if text is None:
        return None
    items = [item.strip() for item in text.split(",")]
    if not all(items):
        raise LapsimError(
            f"--guesses {text!r}: expected pressures with units, e.g. 17psi,26psi (or FRONT:REAR "
            "pairs, 30psi:26psi)"
        )
    if len(items) > MAX_GUESSES:
        raise LapsimError(f"--guesses: {len(items)} pressures; at most {MAX_GUESSES}")
    out: list[Guess] = []
    for item in items:
        parts = [part.strip() for part in item.split(":")]
        if len(parts) > 2 or not all(parts):
            raise LapsimError(f"--guesses {item!r}: expected a pressure or a FRONT:REAR pair")
        values = [to_si(part, "Pa", where="--guesses") for part in parts]
        out.append(values[0] if len(values) == 1 else (values[0], values[1]))
    return out


def _flat(starts: list[Guess]) -> list[float]:
    """Every pressure of the guesses."""
    return [x for g in starts for x in (g if isinstance(g, tuple) else (g,))]


def setup_tire_pressure(
    track: TrackOption,
    car: CarOption,
    out: Annotated[str, out_option(STUDY_OUT_HELP)],
    guesses: Annotated[
        str | None,
        typer.Option(
            "--guesses",
            metavar="P1,P2,...",
            help="Starting pressures with units (e.g. 17psi,26psi,35psi), and for a car with "
            "per-axle pressures (tire.pressure_rear) FRONT:REAR pairs (30psi:26psi); default "
            "the bounds and their middle. Their optima must agree.",
        ),
    ] = None,
    bounds: Annotated[
        str | None,
        typer.Option(
            "--bounds",
            metavar="LO,HI",
            help="Pressures allowed (e.g. 20psi,33psi); default the tyre grip surface's valid "
            "range.",
        ),
    ] = None,
    line: StudyLineOption = None,
    optimize_line: OptimizeLineOption = None,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    step_m: StepOption = None,
    set_: SetOption = None,
    plots: PlotsOption = True,
    gears: StudyGearsOption = "driver",
) -> None:
    """Tyre pressure for the least lap time: a sweep, then a bounded search from each guess."""
    from lapsim.cli import figures, outputs

    step = read_number("--step-m", step_m, "m")
    sets = outputs.parse_sets(set_ or [])
    starts = _guesses(guesses)
    limits = _pressures("--bounds", bounds, 2)
    if limits is not None and not limits[0] < limits[1]:
        raise LapsimError(f"--bounds {bounds!r}: the first pressure must be below the second")
    if limits is not None and starts is not None:
        outside = [g for g in _flat(starts) if not limits[0] <= g <= limits[1]]
        if outside:
            raise LapsimError(
                f"--guesses {guesses!r}: {from_si(outside[0], 'psi'):.4g} psi is outside "
                f"--bounds {bounds!r}"
            )
    spec = study_line_option(line, optimize_line)
    check_engine_options(workers, scheduler)
    own = read_gears(gears)
    check_run(out, track, car)
    with figures.started(plots) as drawer:
        _pressure_into(
            out,
            track,
            car,
            starts,
            limits,
            spec,
            step,
            sets,
            drawer,
            {"workers": workers, "scheduler": scheduler, "gears": own},
        )


def _pressure_into(out, track, car, starts, limits, spec, step, sets, drawer, engine):
    from rich.console import Console

    from lapsim.cli import outputs

    with study_run(out, "setup tire-pressure", track, car, sets, step, spec) as (
        folder,
        vehicle,
        trk,
        line_data,
    ):
        per_axle = vehicle.tire.per_axle
        if not per_axle and starts is not None and any(isinstance(g, tuple) for g in starts):
            raise LapsimError(
                "--guesses: FRONT:REAR pairs are for a car with per-axle pressures; "
                f"{vehicle.name} has one for all four tyres (set tire.pressure_rear to give the "
                "rear tyres their own)"
            )
        console = Console(stderr=True)
        with console.status("setup tire-pressure: starting", spinner="dots") as spinner:
            line = study_line(trk, vehicle, spec, line_data, spinner)
            search = _search_axles if per_axle else _search_one
            result = search(trk, vehicle, starts, limits, line, engine, spinner)
        figure = "plot_axle_pressures" if per_axle else "plot_pressure"
        interrupted = write_study(folder, drawer, result, (figure, "pressure.png"), trk, True)
        status = "interrupted" if interrupted else "complete"
        summary = {
            "command": "setup tire-pressure",
            "track": trk.name,
            "car": vehicle.name,
            **line_summary(line),
            "gears": result.gears,
            "step_m": float(trk.step),
            "per_axle": per_axle,
            **(_axle_summary(result) if per_axle else _one_summary(result)),
            "flat": result.status == "flat",
            "lap_time_s": result.lap.lap_time,
            "baseline_lap_time_s": result.baseline.lap_time,
            "time_gained_s": result.time_gained,
            "lap_schedule": result.schedule,
            "evaluations": len(result.evaluations),
            "success": not interrupted,
            "status": "interrupted" if interrupted else result.status,
            "message": result.message,
        }
        outputs.write_json(folder.path / "summary.json", summary)
        folder.commit(status)
    if per_axle:
        from lapsim.studies.axle_pressures import pair_text as shown

        found, own = result.pressures, result.baseline_pressures
    else:
        from lapsim.studies.tire_pressure import psi as shown  # type: ignore[assignment]

        found, own = result.pressure, result.baseline_pressure
    typer.echo(
        f"{trk.name} / {vehicle.name} {line.headline} {gears_words(result.gears)}: "
        f"{'flat, no optimum' if found is None else shown(found)}; "
        f"{result.baseline.lap_time:.3f} s at {shown(own)} -> {result.lap.lap_time:.3f} s "
        f"({len(result.evaluations)} laps) -> {out}"
    )
    if result.status == "guesses disagree":
        typer.echo(f"note: {result.message}", err=True)
    if interrupted:
        raise Interrupted(
            f"interrupted ({interrupt.reason()}): the best pressure so far is saved in {out}"
        )


def _search_one(trk, vehicle, starts, limits, line, engine, spinner):
    """One pressure for all four tyres (:func:`lapsim.studies.tire_pressure.optimize_pressure`)."""
    from lapsim.studies.tire_pressure import optimize_pressure, psi

    return optimize_pressure(
        trk,
        vehicle,
        guesses=starts,
        bounds=None if limits is None else (limits[0], limits[1]),
        line=line,
        progress=lambda info: spinner.update(
            f"setup tire-pressure: {info['evaluations']} laps, {psi(info['pressure'])} "
            f"{info['lap_time']:.3f} s"
        ),
        stop=interrupt.requested,
        **engine,
    )


def _search_axles(trk, vehicle, starts, limits, line, engine, spinner):
    """Front and rear pressures (:func:`lapsim.studies.axle_pressures.optimize_axle_pressures`);
    a single guess stands for both axles."""
    from lapsim.studies.axle_pressures import optimize_axle_pressures, pair_text

    pairs = None if starts is None else [g if isinstance(g, tuple) else (g, g) for g in starts]
    return optimize_axle_pressures(
        trk,
        vehicle,
        guesses=pairs,
        bounds=None if limits is None else (limits[0], limits[1]),
        line=line,
        progress=lambda info: spinner.update(
            f"setup tire-pressure: {info['evaluations']} laps, {pair_text(info['pressure'])} "
            f"{info['lap_time']:.3f} s"
        ),
        stop=interrupt.requested,
        **engine,
    )


def _kpa_psi(pressure: float, name: str = "pressure") -> dict[str, float]:
    return {
        f"{name}_psi": round(from_si(pressure, "psi"), 6),
        f"{name}_kpa": round(pressure / 1e3, 6),
    }


def _one_summary(result) -> dict:
    return {
        "optimum": None if result.pressure is None else _kpa_psi(result.pressure),
        "baseline": _kpa_psi(result.baseline_pressure),
        "bounds_psi": [round(from_si(b, "psi"), 6) for b in result.bounds],
        "guesses": [
            {
                "guess_psi": round(from_si(g.guess, "psi"), 6),
                "pressure_psi": round(from_si(g.pressure, "psi"), 6),
                "lap_time_s": g.lap_time,
                "laps": g.laps,
            }
            for g in result.guesses
        ],
    }


def _pair(pair, prefix: str = "pressure") -> dict[str, float]:
    from lapsim.studies.axle_pressures import pair_fields

    return pair_fields(pair, prefix, digits=6)


def _axle_summary(result) -> dict:
    return {
        "optimum": None if result.pressures is None else _pair(result.pressures),
        "baseline": _pair(result.baseline_pressures),
        "bounds_psi": [round(from_si(b, "psi"), 6) for b in result.bounds],
        "guesses": [
            {
                **_pair(g.guess, "guess"),
                **_pair(g.pressures),
                "lap_time_s": g.lap_time,
                "laps": g.laps,
            }
            for g in result.guesses
        ],
    }


def fit_tire(
    data: Annotated[
        str,
        typer.Argument(
            metavar="DATA.csv",
            help="Measurements: pressure_psi or pressure_kpa, speed_mps or speed_kph, "
            "friction_coeff, optionally load_n.",
        ),
    ],
    out: Annotated[
        str,
        typer.Option(
            "--out",
            "-o",
            metavar="TIRE.toml",
            help="The [tire] section to write (and a plot beside it, the same name in .png).",
        ),
    ],
    plots: PlotsOption = True,
) -> None:
    """Fit a tyre grip surface (friction over pressure and speed) to measurements."""
    from pathlib import Path

    from lapsim.io.atomic import atomic_path
    from lapsim.io.tire_data import FIT_HEADER, read_tire_data, tire_toml
    from lapsim.vehicle.tire_fit import fit_grip_surface

    target = Path(out)
    picture = target.with_suffix(".png")
    for path in (target, picture) if plots else (target,):
        if path.is_dir():
            raise LapsimError(f"--out {out}: {path} is a folder; expected a file name")
    if target.exists():
        head = target.read_text(encoding="utf-8", errors="replace")[: len(FIT_HEADER)]
        if head != FIT_HEADER:
            raise LapsimError(
                f"--out {out}: the file exists and was not written by lapsim fit-tire; "
                "give another name (lapsim replaces only what it wrote)"
            )
    elif plots and picture.exists():
        raise LapsimError(
            f"--out {out}: {picture} exists and was not written with it by lapsim fit-tire; "
            "give another name"
        )
    measured = read_tire_data(data)
    fit = fit_grip_surface(measured.pressure, measured.speed, measured.mu, measured.load)
    with atomic_path(target) as tmp:
        tmp.write_text(tire_toml(fit, measured.name), encoding="utf-8")
    if plots:
        from lapsim.cli.figures import draw

        draw("plot_tire_fit", picture, fit, measured)
    typer.echo(
        f"{measured.name}: {fit.points} measurements, R^2 = {fit.r_squared:.4f}, RMS = "
        f"{fit.rms:.4g}; friction {fit.mu:.4g} at "
        f"{from_si(fit.surface.pressure_ref, 'psi'):.4g} psi and {fit.surface.speed_ref:.4g} m/s "
        f"-> {out}"
    )


__all__ = ["fit_tire", "setup_tire_pressure"]
