"""The figures each racing-line method reports beside its line (:attr:`LineResult.diagnostics
<lapsim.optimize.result.LineResult.diagnostics>`): one frozen record per method.

Fields are SI without a unit suffix; :meth:`Diagnostics.summary` gives them JSON-ready under the
keys ``summary.json`` carries, the unit appended (``lap_time_ocp`` [s] -> ``lap_time_ocp_s``).
A field that is None is a figure the run did not get to (a solve interrupted before it) and is
left out of the summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from enum import Enum, StrEnum
from numbers import Integral, Real
from typing import Any, ClassVar

from lapsim.optimize.result import LineStatus

__all__ = [
    "Diagnostics",
    "GatesDiagnostics",
    "LocalMinimum",
    "MincurvDiagnostics",
    "MintimeDiagnostics",
    "ScheduleEnd",
    "ShortestDiagnostics",
    "StartStop",
    "StopReason",
]


#: Field metadata: the summary key carries the unit ([s], [m], [1/m]) ...
SECONDS, METRES, PER_METRE = {"unit": "s"}, {"unit": "m"}, {"unit": "1pm"}
#: ... or the field is left out of the summary (a typed figure that the message also states).
INTERNAL = {"summary": False}


def _plain(value: Any) -> Any:
    """``value`` as JSON takes it: records as dicts, enums as their text, NumPy scalars as
    Python numbers, tuples as lists."""
    if isinstance(value, Diagnostics):
        return value.summary()
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        return float(value)
    return value


@dataclass(frozen=True, slots=True, kw_only=True)
class Diagnostics:
    """A method's figures; this base, with none, is ``centerline``'s."""

    #: Whether :meth:`summary` leaves out fields that are None.
    _omit_none: ClassVar[bool] = True

    def summary(self) -> dict[str, Any]:
        """The figures JSON-ready, keyed as ``summary.json`` has them."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if not f.metadata.get("summary", True) or (value is None and self._omit_none):
                continue
            if f.metadata.get("flatten"):
                out.update(value.summary())
                continue
            unit = f.metadata.get("unit")
            out[f"{f.name}_{unit}" if unit else f.name] = _plain(value)
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class ShortestDiagnostics(Diagnostics):
    """``shortest``: ``line_length_gates``, the polygon through the gate points. [m]"""

    line_length_gates: float = field(metadata=METRES)


@dataclass(frozen=True, slots=True, kw_only=True)
class MincurvDiagnostics(Diagnostics):
    """``mincurv``'s figures, the first three per re-linearization."""

    curvature_error: tuple[float, ...]  # [1/m] |linearized - actual| curvature, the largest
    step_length: tuple[float, ...]  # [-] the accepted step along the QP's
    max_move: tuple[float, ...] = field(metadata=METRES)  # the largest lateral move of a gate
    curvature_rms: float = field(metadata=PER_METRE)  # [1/m] of the returned line
    qp_time: float = field(metadata=SECONDS)  # set-up and solve of the QPs
    newton_iterations: int  # Clarabel's iterations in all
    optimized_gates: int


class StopReason(StrEnum):
    """Why one ``gates`` start ended (:attr:`StartStop.reason`)."""

    RELATIVE_GAIN = "relative_gain"  # converged: the gain stayed <= tol x lap time
    SMALL_GRADIENT = "small_gradient"  # converged: no step gains, the gradient promises <= tol
    BOUNDS = "bounds"  # converged: no step gains, the bounds block the gradient
    SWITCH = "switch"  # stalled: no step gains though the gradient promises more than tol
    ITERATION_LIMIT = "iteration_limit"  # max_iter
    TIME_LIMIT = "time_limit"  # max_time
    INTERRUPTED = "interrupted"  # Ctrl-C, a callback, an error in another start
    START_STALLS = "start_stalls"  # the car stalls on the start line


@dataclass(frozen=True, slots=True, kw_only=True)
class StartStop(Diagnostics):
    """How one ``gates`` start ended: its status and message, and the figures behind them.

    ``promised_gain`` is what the smallest trial step along the projected gradient would gain
    to first order (negative: a loss, the step pushed back inside the bounds), for the
    reasons ``RELATIVE_GAIN``, ``SMALL_GRADIENT``, ``BOUNDS`` and ``SWITCH``. A stall
    (``SWITCH``) also has that step's size, the lap-time change it actually gives (> 0: a
    loss), and where the gear choice or a shift switches between the two lines:
    ``switch_places`` places (0: none, the lap time is not smooth there), the one that
    changes the lap time most at ``switch_distance`` along the line, by ``switch_change`` up
    to the next. Only ``status`` and ``message`` go into the summary.
    """

    status: LineStatus
    message: str
    reason: StopReason = field(metadata=INTERNAL)
    promised_gain: float | None = field(default=None, metadata=INTERNAL)  # [s]
    # [-] largest move of a gate in lambda
    trial_step: float | None = field(default=None, metadata=INTERNAL)
    actual_change: float | None = field(default=None, metadata=INTERNAL)  # [s]
    switch_places: int | None = field(default=None, metadata=INTERNAL)
    switch_distance: float | None = field(default=None, metadata=INTERNAL)  # [m]
    switch_change: float | None = field(default=None, metadata=INTERNAL)  # [s]


@dataclass(frozen=True, slots=True, kw_only=True)
class LocalMinimum(Diagnostics):
    """Where one ``gates`` start ended."""

    _omit_none: ClassVar[bool] = False

    start: str  # the start line's name
    lap_time: float = field(metadata=SECONDS)  # the lap simulation on the line as returned
    start_lap_time: float = field(metadata=SECONDS)  # the objective on the start line
    # the lap simulation on the start line as the track's line
    start_line_lap_time: float = field(metadata=SECONDS)
    iterations: int
    solve_time: float = field(metadata=SECONDS)  # wall clock of that start
    model_lap_time: float = field(metadata=SECONDS)  # the objective on the sampled spline
    stop: StartStop = field(metadata={"flatten": True})  # status and message in the summary
    distinct: bool  # the fastest of a group of minima closer than distinct_tol
    same_as: str | None  # else the start whose minimum it is
    max_offset_to_best: float = field(metadata=METRES)  # from the fastest minimum's line
    lam_fingerprint: str  # a short hash of the line's lambdas rounded to 1e-3


@dataclass(frozen=True, slots=True, kw_only=True)
class GatesDiagnostics(Diagnostics):
    """``gates``' figures: every start's minimum, fastest first, and the counts of the run.
    With no start evaluated, only ``local_minima`` (empty)."""

    local_minima: tuple[LocalMinimum, ...]
    start: str | None = None  # the returned start
    gate_step: float | None = field(default=None, metadata=METRES)
    design_gates: int | None = None
    model_lap_time: float | None = field(default=None, metadata=SECONDS)  # of the returned start
    returned_iteration: int | None = None  # the iterate of the returned start's line
    total_iterations: int | None = None
    lap_evaluations: int | None = None
    gradient_evaluations: int | None = None
    workers: int | None = None


class ScheduleEnd(StrEnum):
    """How ``mintime``'s rounds of optimal control, lap simulation and gear schedule ended
    (:attr:`MintimeDiagnostics.schedule`)."""

    STABLE = "stable"  # the lap simulation of the line drives the schedule it was solved on
    CYCLE = "cycle"  # the schedule came back to one solved on before
    ROUND_LIMIT = "round_limit"  # still changing after max_rounds rounds
    STOPPED = "stopped"  # a solve did not converge (see the status) or was interrupted


@dataclass(frozen=True, slots=True, kw_only=True)
class MintimeDiagnostics(Diagnostics):
    """``mintime``'s figures. A solve interrupted before IPOPT has only ``model``,
    ``warm_start`` and perhaps ``time_warm_start``; the ``point_mass`` figures are the first
    stage of the load-transfer model.

    The lap time is the lap simulation's (:attr:`LineResult.lap_time
    <lapsim.optimize.result.LineResult.lap_time>`, ``lap_time_s``); ``lap_time_ocp`` is the
    optimal control's lap of the returned line, a check of their agreement, and ``ocp_gap``
    the difference (optimal control minus lap simulation). The ``round_*`` figures are one per
    round of the final model, in order.
    """

    model: str
    step: float | None = field(default=None, metadata=METRES)  # of the optimization grid
    warm_start: str
    gears: str | None = None  # the schedule source (MintimeOptions.gears)
    # the optimal control lap time of the returned line
    lap_time_ocp: float | None = field(default=None, metadata=SECONDS)
    ocp_gap: float | None = field(default=None, metadata=SECONDS)
    rounds: int | None = None  # rounds of the final model
    best_round: int | None = None  # the round whose line is returned, from 1
    schedule: ScheduleEnd | None = None
    shifts: int | None = None  # gear changes of the returned line's schedule on the grid
    round_lap_times_ocp: tuple[float, ...] | None = field(default=None, metadata=SECONDS)
    # the lap simulation of each round's line (None: it could not be driven)
    round_lap_times: tuple[float | None, ...] | None = field(default=None, metadata=SECONDS)
    round_iterations: tuple[int, ...] | None = None
    ipopt_iterations: int | None = None
    ipopt_status: str | None = None
    # the warm start's lap simulation
    lap_time_start: float | None = field(default=None, metadata=SECONDS)
    time_warm_start: float | None = field(default=None, metadata=SECONDS)
    time_ipopt: float | None = field(default=None, metadata=SECONDS)
    time_build: float | None = field(default=None, metadata=SECONDS)
    ipopt_iterations_point_mass: int | None = None
    lap_time_ocp_point_mass: float | None = field(default=None, metadata=SECONDS)
