"""``mintime``: the minimum-lap-time racing line as an optimal control problem (CasADi, IPOPT).

The car's models are in :mod:`lapsim.optimize.ocp_models` (their gearbox in
:mod:`lapsim.optimize.ocp_gearbox`), the transcription in :mod:`lapsim.optimize.ocp_nlp`, the
grid and the moves of lines between it and the track in :mod:`lapsim.optimize.mintime_grid`.
This module runs the rounds (optimal control on a gear schedule, lap simulation of its line,
that lap's schedule; again until the schedule stops changing) for the point mass and, for
``"load_transfer"``, then for the double track, and returns the line on the track's gates.
The method, its equations, references and measured figures: ``docs/methods/mintime.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from importlib import import_module
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim import interrupt
from lapsim.errors import LapsimError
from lapsim.optimize.common import grid_step, make_result, offset_to_lambda
from lapsim.optimize.diagnostics import MintimeDiagnostics, ScheduleEnd
from lapsim.optimize.mintime_grid import (
    LIMIT_BUFFER,
    along_line,
    grid_limits,
    guess_from_point_mass,
    guess_on_grid,
    smoothed_grid,
    to_track_lambda,
)
from lapsim.optimize.options import GEAR_SOURCES, MODELS, WARM_STARTS, MintimeOptions
from lapsim.optimize.result import LineStatus

if TYPE_CHECKING:
    from lapsim.optimize.ocp_gearbox import GridSchedule
    from lapsim.optimize.ocp_nlp import Outcome
    from lapsim.optimize.result import LineResult
    from lapsim.simulate.result import LapResult
    from lapsim.track.track import Track
    from lapsim.vehicle.config import Vehicle

__all__ = [
    "LIMIT_BUFFER",
    "MODELS",
    "WARM_STARTS",
    "MintimeOptions",
    "default_grid_step",
    "optimize_mintime",
]

#: Default optimization grid step of each model. [m]
DEFAULT_STEP = {"point_mass": 2.0, "load_transfer": 3.0}


def optimize_mintime(
    track: Track,
    vehicle: Vehicle,
    *,
    margin: float | None = None,
    progress=None,
    options: MintimeOptions | None = None,
    **keywords: Any,
) -> LineResult[MintimeDiagnostics]:
    """Minimum-lap-time line and speed profile by optimal control, on the gearbox the lap
    simulation drives.

    The optimal control drives a gear schedule (the gear at each station, the shifts' torque
    cuts, the rev limits and the torque lag, :mod:`lapsim.optimize.ocp_gearbox`), first that
    of the lap simulation of the warm start's line; the lap simulation of its line
    (``gears``: the driver model's gear choice, or with ``"optimal"`` the least-time schedule
    of the exact dynamic programme) gives the next schedule, and so on until the
    schedule repeats: the one it was solved on (stable), or an earlier one (a cycle), or
    ``max_rounds`` rounds. The line returned is the round's whose lap simulation is the
    fastest; the lap time is that lap simulation's.

    Parameters
    ----------
    track : Track
        A closed circuit (flying lap) or an open course (from 1 m/s, see above).
    vehicle : Vehicle
        The car. The load-transfer model needs ``chassis.yaw_inertia`` and
        ``tire.magic_formula``.
    margin : float, optional
        Clearance between the car's side and the track edge, default 0.25 m. [m]
    progress : callable, optional
        Called after every IPOPT iteration with a dict: ``iteration``, ``lap_time`` (the
        optimal control lap time of the iterate) [s], ``infeasibility`` (largest constraint
        violation, scaled) [-], ``message`` (with the round). Raising KeyboardInterrupt in it
        stops the solve like Ctrl-C does.
    options : MintimeOptions, optional
        ``model``, ``step``, ``warm_start``, ``gears``, ``max_rounds``, ``max_iter``,
        ``tol``, ``verbose`` (see :class:`~lapsim.optimize.options.MintimeOptions`), default
        ``MintimeOptions()``.
    **keywords
        The fields of :class:`~lapsim.optimize.options.MintimeOptions`, set on top of
        ``options`` (``optimize_mintime(track, car, model="load_transfer")``).

    Returns
    -------
    LineResult
        ``lap_time`` is the lap simulation's on the line. ``iterations`` counts IPOPT
        iterations of every round; ``history`` is the optimal control lap time of every
        iterate (each round's start included) [s]. ``diagnostics``
        (:class:`~lapsim.optimize.diagnostics.MintimeDiagnostics`) holds ``lap_time_ocp``
        (the optimal control lap time of the returned line) and ``ocp_gap`` (it less the lap
        time) [s], the rounds (``rounds``, ``best_round``, ``schedule``, ``shifts``,
        ``round_lap_times_ocp``, ``round_lap_times``, ``round_iterations``), ``model``,
        ``gears``, ``ipopt_iterations``, ``ipopt_status``, ``step`` [m], ``warm_start``,
        ``lap_time_start`` and the times ``time_warm_start``, ``time_build``, ``time_ipopt``
        [s]; the load-transfer model adds ``ipopt_iterations_point_mass`` and
        ``lap_time_ocp_point_mass`` (its point-mass rounds).

        A stopped, failed or interrupted (Ctrl-C) solve in any round returns
        ``success=False``, status ``"max_iterations"``, ``"solver_failed"`` or
        ``"interrupted"`` and the fastest line by lap simulation among the start and every
        round's last and best feasible iterate. A point-mass run whose best line re-simulates
        no faster than the start returns the start with status ``"not_improved"``.

    Raises
    ------
    LapsimError
        An unknown option value or (load transfer) a vehicle without
        ``chassis.yaw_inertia`` or ``tire.magic_formula``.

    Examples
    --------
    >>> from lapsim import load_track, load_vehicle, optimize_line
    >>> car = load_vehicle("tum-research-car")
    >>> res = optimize_line(load_track("berlin_2018"), car, "mintime")
    >>> round(res.diagnostics.lap_time_ocp), round(res.lap_time)
    (86, 86)
    """
    started = time.perf_counter()
    opts = MintimeOptions.build(options, keywords)
    model = opts.model
    step = default_grid_step(track, model) if opts.step is None else opts.step
    from lapsim.optimize import ocp_models
    from lapsim.optimize.methods import METHODS

    point_mass = ocp_models.PointMass.from_vehicle(vehicle)
    ocp = point_mass if model == "point_mass" else ocp_models.DoubleTrack.from_vehicle(vehicle)
    gears = GEAR_SOURCES[opts.gears]
    bare = MintimeDiagnostics(model=model, warm_start=opts.warm_start, gears=opts.gears)
    try:
        module, name = METHODS[opts.warm_start]
        start = getattr(import_module(module), name)(track, vehicle, margin=margin)
    except KeyboardInterrupt:
        start = None
    if start is None or start.status == LineStatus.INTERRUPTED or interrupt.requested():
        lam = offset_to_lambda(track, np.zeros(len(track))) if start is None else start.lam
        which = "reference line" if start is None else f"{opts.warm_start} start's best line"
        return make_result(
            track,
            vehicle,
            "mintime",
            lam,
            status=LineStatus.INTERRUPTED,
            message=f"interrupted in the {opts.warm_start} warm start; returning the {which}",
            iterations=0,
            started=started,
            diagnostics=bare,
            gears=gears,
        )
    time_warm_start = time.perf_counter() - started
    bare = replace(bare, time_warm_start=time_warm_start)
    runner = None
    try:
        grid = smoothed_grid(track, step)
        runner = _Rounds(track, vehicle, grid, margin, opts, progress)
        start_lap = start.lap if gears is None else runner.drive(start.lam)
        first_guess = guess_on_grid(track, grid, start.lam, start_lap, *runner.limits)
        first_schedule = runner.schedule_of(first_guess.offset, start_lap)
        ends = {point_mass.name: runner.iterate(point_mass, first_guess, first_schedule)}
        pm_last = runner.done[-1]
        if model == "load_transfer" and pm_last.outcome.status in _GO_ON:
            if pm_last.outcome.status == LineStatus.CONVERGED:
                guess = guess_from_point_mass(point_mass, grid, pm_last.outcome.values)
                schedule = pm_last.next_schedule or pm_last.schedule
            else:
                guess, schedule = first_guess, first_schedule
            ends[ocp.name] = runner.iterate(ocp, guess, schedule)
            first_dt = next(r for r in runner.done if r.model == ocp.name)
            if (
                guess is not first_guess
                and first_dt.outcome.status == LineStatus.SOLVER_FAILED
                and not interrupt.requested()
            ):
                # the point-mass solution is the better start nearly always, but not always
                # (on Shanghai IPOPT finds the double track infeasible from it): once more
                # from the warm start's line, which is a feasible line of the track
                runner.retried = True
                ends[ocp.name] = runner.iterate(ocp, first_guess, schedule)
    except KeyboardInterrupt:  # while building a problem (IPOPT's own stop is handled there)
        if runner is None or not runner.done:
            return make_result(
                track,
                vehicle,
                "mintime",
                start.lam,
                status=LineStatus.INTERRUPTED,
                message=f"interrupted before IPOPT started; returning the {opts.warm_start} start",
                iterations=0,
                started=started,
                diagnostics=bare,
                gears=gears,
            )
        runner.done[-1].outcome.status = LineStatus.INTERRUPTED
        runner.done[-1].outcome.message = "interrupted"
        ends[runner.done[-1].model] = ScheduleEnd.STOPPED
    return _result(track, vehicle, runner, ocp.name, ends, start, start_lap, bare, started)


def default_grid_step(track: Track, model: str) -> float:
    """The optimization grid step used when none is given: 2 m (point mass) or 3 m (load
    transfer) on circuits, scaled by the track kind's station spacing elsewhere (0.5 m and
    0.75 m on Formula Student courses, whose corners are a few metres in radius). [m]"""
    from lapsim.track.track import default_step

    return DEFAULT_STEP[model] * default_step(track.kind) / default_step("circuit")


#: A stage's statuses after which the load-transfer model is still solved.
_GO_ON = (LineStatus.CONVERGED, LineStatus.SOLVER_FAILED)


# --- the rounds: optimal control -> lap simulation -> schedule --------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class Round:
    """One optimal control solve on a gear schedule, and the lap simulation of its line."""

    model: str  # the model's name ("point_mass", "load_transfer")
    outcome: Outcome  # the IPOPT solve
    schedule: GridSchedule  # the schedule it drove
    lam: np.ndarray  # its line on the track's gates [-]
    lap: LapResult | None  # the lap simulation of that line (None: it could not be driven)
    next_schedule: GridSchedule | None  # that lap's schedule on the grid

    @property
    def lap_time(self) -> float:
        """The lap simulation's lap time on the line (inf if it could not be driven). [s]"""
        return np.inf if self.lap is None else float(self.lap.lap_time)


class _Rounds:
    """Runs and keeps the rounds of one ``mintime`` run (see :func:`optimize_mintime`)."""

    def __init__(self, track, vehicle, grid, margin, opts: MintimeOptions, progress):
        self.track, self.vehicle, self.grid, self.margin = track, vehicle, grid, margin
        self.limits = grid_limits(track, grid, vehicle, margin)
        self.opts, self.progress = opts, progress
        self.gears = GEAR_SOURCES[opts.gears]
        self.shift_time = float(vehicle.transmission.shift_time)
        self.done: list[Round] = []
        self.retried = False  # the double track was solved again from the warm start

    def lam_of(self, values) -> np.ndarray:
        """The line of a solution's offsets on the track's gates."""
        return to_track_lambda(self.track, self.grid, self.vehicle, self.margin, values["n"])

    def drive(self, lam) -> LapResult:
        """The lap simulation of the line through ``lam`` (as :func:`make_result` drives it)."""
        from lapsim.simulate.lap import simulate_lap

        path = self.track.line(np.clip(lam, 0.0, 1.0))
        return simulate_lap(path, self.vehicle, name=self.track.name, gears=self.gears)

    def schedule_of(self, offset, lap: LapResult) -> GridSchedule:
        """The schedule of ``lap`` (driven on the line at ``offset`` from the grid's stations)."""
        from lapsim.optimize.ocp_gearbox import schedule_on_grid

        along = along_line(self.grid, offset, lap.length)
        return schedule_on_grid(
            lap, along, self.grid.distance, float(self.grid.length), self.shift_time
        )

    def solve(self, ocp, guess, schedule: GridSchedule, multipliers=None) -> Round:
        """One round: the optimal control on ``schedule``, the lap simulation of its line;
        ``guess`` and ``multipliers`` the start (see :meth:`Problem.solve
        <lapsim.optimize.ocp_nlp.Problem.solve>`)."""
        from lapsim.optimize.ocp_models import SPEED_MIN
        from lapsim.optimize.ocp_nlp import Problem

        number = sum(r.model == ocp.name for r in self.done) + 1
        budget = self.opts.max_iter - sum(r.outcome.iterations for r in self.done)
        data = ocp.gearbox.data(schedule)
        fixed = None if self.track.closed else {"v": SPEED_MIN}
        problem = Problem(ocp, self.grid, *self.limits, guess, fixed, data)
        outcome = problem.solve(
            max_iter=max(budget, 0),
            tol=self.opts.tol,
            verbose=self.opts.verbose,
            progress=_in_round(self.progress, ocp.name, number),
            multipliers=multipliers,
        )
        lam = self.lam_of(outcome.values)
        try:
            lap = self.drive(lam)
            next_schedule = self.schedule_of(outcome.values["n"], lap)
        except LapsimError:
            lap, next_schedule = None, None
        done = Round(ocp.name, outcome, schedule, lam, lap, next_schedule)
        self.done.append(done)
        return done

    def iterate(self, ocp, guess, schedule: GridSchedule) -> ScheduleEnd:
        """Rounds of ``ocp`` from ``guess`` on ``schedule`` until the schedule repeats, a
        solve does not converge, or ``max_rounds``; says which."""
        seen, multipliers = [schedule], None
        for _ in range(self.opts.max_rounds):
            done = self.solve(ocp, guess, schedule, multipliers)
            if done.outcome.status != LineStatus.CONVERGED or done.next_schedule is None:
                return ScheduleEnd.STOPPED
            if interrupt.requested():
                done.outcome.status = LineStatus.INTERRUPTED
                done.outcome.message += "; interrupted after it"
                return ScheduleEnd.STOPPED
            nxt = done.next_schedule
            if nxt.matches(schedule):
                return ScheduleEnd.STABLE
            if any(nxt.matches(s) for s in seen):
                return ScheduleEnd.CYCLE
            seen.append(nxt)
            schedule, guess = nxt, done.outcome.values
            multipliers = done.outcome.multipliers
        return ScheduleEnd.ROUND_LIMIT


def _in_round(progress, model: str, number: int):
    """``progress`` with the round in its message (None stays None)."""
    if progress is None:
        return None
    label = f"{model.replace('_', ' ')} round {number}"

    def report(info: dict) -> None:
        progress({**info, "message": f"{label}: {info.get('message', '')}"})

    return report


# --- the result ---------------------------------------------------------------------------


def _result(track, vehicle, runner: _Rounds, final: str, ends, start, start_lap, bare, started):
    """The LineResult of the rounds: the fastest converged round of the final model, or (a
    round stopped) the fastest line found; with the diagnostics and the message."""
    rounds = runner.done
    last = rounds[-1]
    final_rounds = [r for r in rounds if r.model == final]
    status = last.outcome.status if ends.get(last.model) == ScheduleEnd.STOPPED else None
    converged = [
        r for r in final_rounds if r.outcome.status == LineStatus.CONVERGED and r.lap is not None
    ]
    if status is None and converged:
        status = LineStatus.CONVERGED
        best = min(converged, key=lambda r: r.lap_time)
        chosen: Round | None = best
        lam, lap_time_ocp = best.lam, best.outcome.lap_time
        which = ""
    else:
        if status is None:  # no round of the final model could be driven
            status = LineStatus.SOLVER_FAILED
        chosen, lam, lap_time_ocp, which = _best_line(runner, start, start_lap)
    message = _message(runner, final, ends, chosen, lap_time_ocp)
    if which:
        message += f"; returning {which}"
    pm_rounds = [r for r in rounds if r.model == "point_mass"]
    two_stages = final != "point_mass"
    diagnostics = replace(
        bare,
        step=grid_step(runner.grid),
        lap_time_ocp=lap_time_ocp,
        rounds=len(final_rounds),
        best_round=None if chosen is None else _number_of(rounds, chosen),
        schedule=ends.get(final, ScheduleEnd.STOPPED),
        shifts=None if chosen is None else chosen.schedule.shifts,
        round_lap_times_ocp=tuple(r.outcome.lap_time for r in final_rounds),
        round_lap_times=tuple(None if r.lap is None else r.lap_time for r in final_rounds),
        round_iterations=tuple(r.outcome.iterations for r in final_rounds),
        ipopt_iterations=sum(r.outcome.iterations for r in rounds),
        ipopt_status=(last if chosen is None else chosen).outcome.ipopt_status,
        lap_time_start=start_lap.lap_time,
        time_ipopt=sum(r.outcome.solve_time for r in rounds),
        time_build=sum(r.outcome.build_time for r in rounds),
        ipopt_iterations_point_mass=(
            sum(r.outcome.iterations for r in pm_rounds) if two_stages else None
        ),
        lap_time_ocp_point_mass=pm_rounds[-1].outcome.lap_time if two_stages else None,
    )
    history = [t for r in rounds for t in r.outcome.history]
    iterations = diagnostics.ipopt_iterations or 0

    def result_of(lam, status, message, diagnostics):
        # the lap of a round's own line is driven already
        driven = next((r.lap for r in rounds if r.lam is lam and r.lap is not None), None)
        out = make_result(
            track,
            vehicle,
            "mintime",
            lam,
            status=status,
            message=message,
            iterations=iterations,
            started=started,
            history=history,
            diagnostics=diagnostics,
            gears=runner.gears,
            lap=driven,
        )
        gap = None if diagnostics.lap_time_ocp is None else diagnostics.lap_time_ocp - out.lap_time
        return replace(out, diagnostics=replace(diagnostics, ocp_gap=gap))

    result = result_of(lam, status, message, diagnostics)
    # the lap simulation judges lines with the point mass's physics: only there is a line that
    # re-simulates slower than the start a worse line (the load-transfer model may rightly
    # prefer a line the point mass drives more slowly)
    # (an equal time is a start that was optimal already, a straight say: the solve stands)
    if (
        final == "point_mass"
        and status == LineStatus.CONVERGED
        and result.lap_time > start_lap.lap_time * (1.0 + 1e-9)
    ):
        return result_of(
            start.lam,
            LineStatus.NOT_IMPROVED,
            f"{message}; but the line re-simulates in {result.lap_time:.3f} s, not faster "
            f"than the {start.method} start ({start_lap.lap_time:.3f} s); returning the start",
            replace(diagnostics, lap_time_ocp=None, best_round=None, shifts=None),
        )
    return result


def _number_of(rounds: list[Round], chosen: Round) -> int:
    """The number (from 1) of ``chosen`` among the rounds of its model."""
    return [r for r in rounds if r.model == chosen.model].index(chosen) + 1


def _message(runner: _Rounds, final: str, ends, chosen: Round | None, lap_time_ocp) -> str:
    """What the rounds did, stage by stage, and the agreement of the returned round (when its
    last iterate's line is returned: ``lap_time_ocp`` is its optimal control lap time)."""
    parts = []
    for model, end in ends.items():
        rounds = [r for r in runner.done if r.model == model]
        last = rounds[-1]
        count = f"{len(rounds)} round{'s' if len(rounds) > 1 else ''}"
        text = {
            ScheduleEnd.STABLE: f"gear schedule stable after {count}",
            ScheduleEnd.CYCLE: f"gear schedule back to an earlier one after {count}",
            ScheduleEnd.ROUND_LIMIT: f"gear schedule still changing after {count}",
            ScheduleEnd.STOPPED: f"round {len(rounds)}",
        }[end]
        parts.append(f"{model.replace('_', ' ')}: {text}; {last.outcome.message}")
    if final != "point_mass" and final not in ends:
        parts.append("the load-transfer model was not solved")
    elif runner.retried:
        parts.append(
            "load transfer solved again from the warm start after it failed from the "
            "point-mass solution"
        )
    if chosen is not None and lap_time_ocp is not None:
        ocp, sim = lap_time_ocp, chosen.lap_time
        parts.append(
            f"round {_number_of(runner.done, chosen)}'s optimal control lap {ocp:.3f} s, "
            f"{100.0 * (ocp / sim - 1.0):+.2f} % from the lap simulation of its line"
        )
    return "; ".join(parts)


def _best_line(runner: _Rounds, start, start_lap):
    """The fastest, by lap simulation, of the start line and of every round's last and best
    feasible iterate (the lap simulation's point-mass physics is the common yardstick).
    Returns ``(round or None, lam, its optimal control lap time or None, which)``."""
    best: tuple[Round | None, np.ndarray, float | None, str, float] = (
        None,
        start.lam,
        None,
        f"the {start.method} start",
        start_lap.lap_time,
    )
    for r in runner.done:
        label = f"the {r.model.replace('_', ' ')} stage's round {_number_of(runner.done, r)}"
        if r.lap_time < best[4]:
            best = (r, r.lam, r.outcome.lap_time, f"the last iterate of {label}", r.lap_time)
        if r.outcome.best_values is None:
            continue
        lam = runner.lam_of(r.outcome.best_values)
        try:
            lap_time = runner.drive(lam).lap_time
        except LapsimError:
            continue
        if lap_time < best[4]:
            name = f"the best feasible iterate of {label} (iteration {r.outcome.best_iteration})"
            best = (r, lam, None, name, lap_time)
    chosen, lam, ocp, name, lap_time = best
    return chosen, lam, ocp, f"{name}, the fastest line found ({lap_time:.3f} s simulated)"
