"""The options of each racing-line method as a frozen, typed object, checked when it is made.

``optimize_line(track, car, "gates", max_iter=5)`` and ``lapsim optimize --option max_iter=5``
build a :class:`GatesOptions` once (an unknown key is an error that lists the valid ones, a bad
value one that names the option, the value and what it must be); the method reads its fields.
This module imports nothing heavy, so the command line checks options before any work.

>>> GatesOptions(starts="centre,outside", max_iter=50).starts
('centre', 'outside')
>>> GatesOptions.build(keywords={"max_itr": 5})
Traceback (most recent call last):
...
lapsim.errors.LapsimError: option 'max_itr' is not an option of method 'gates'; it takes \
gate_step, starts, max_iter, tol, step_tol, max_time, direction, distinct_tol, smoothing, workers
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from numbers import Integral, Real
from typing import Any, ClassVar, Literal, Self, get_args

from lapsim.errors import LapsimError

__all__ = [
    "CenterlineOptions",
    "GatesOptions",
    "MethodOptions",
    "MincurvOptions",
    "MintimeOptions",
    "ShortestOptions",
]

Start = Literal["centre", "inside", "outside", "mincurv"]
Direction = Literal["lbfgs", "gradient"]
Model = Literal["point_mass", "load_transfer"]
WarmStart = Literal["mincurv", "centerline"]
#: The start lines of ``gates``, the search directions, the ``mintime`` models and warm starts.
STARTS: tuple[Start, ...] = get_args(Start)
DIRECTIONS: tuple[Direction, ...] = get_args(Direction)
MODELS: tuple[Model, ...] = get_args(Model)
WARM_STARTS: tuple[WarmStart, ...] = get_args(WarmStart)
#: Where ``mintime`` takes the gear schedule its optimal control drives from: the name of the
#: option value and the ``gears`` argument of :func:`lapsim.simulate.lap.simulate_lap` that
#: drives the lap whose schedule it takes (None: the driver model's own gear choice;
#: "optimal": the least-time schedule of :func:`lapsim.simulate.gears.least_time_schedule`).
GEAR_SOURCES: dict[str, str | None] = {"driver": None, "optimal": "optimal"}


@dataclass(frozen=True, slots=True, kw_only=True)
class MethodOptions:
    """The options of one method: its fields, checked and normalized when the object is made
    (a number becomes a float or an int, a comma-separated ``starts`` a tuple)."""

    #: The method these options belong to.
    method: ClassVar[str] = ""
    #: The method's keyword arguments beyond these options that only the Python API takes:
    #: objects with no text form, such as solver settings.
    api_keywords: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in the order the command line lists them."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def check_keys(cls, keys: Iterable[str], *, where: str = "option", api: bool = True) -> None:
        """Raise :class:`LapsimError` naming the valid keys if one of ``keys`` is not an
        option (with ``api``, nor one of :attr:`api_keywords`); ``where`` names the source
        (``"--option"`` on the command line)."""
        valid = cls.names() + (cls.api_keywords if api else ())
        unknown = [key for key in keys if key not in valid]
        if unknown:
            takes = f"it takes {', '.join(valid)}" if valid else "it takes no options"
            raise LapsimError(
                f"{where} {unknown[0]!r} is not an option of method {cls.method!r}; {takes}"
            )

    @classmethod
    def build(
        cls,
        options: MethodOptions | None = None,
        keywords: Mapping[str, Any] | None = None,
        *,
        where: str = "option",
        api: bool = True,
    ) -> Self:
        """The options from an object of this class (or None: the defaults) with
        ``keywords`` set on top; ``where`` and ``api`` as in :meth:`check_keys`."""
        keywords = dict(keywords or {})
        cls.check_keys(keywords, where=where, api=api)
        if options is None:
            return cls(**keywords)
        if not isinstance(options, cls):
            raise LapsimError(
                f"{cls.method}: options must be a {cls.__name__}, got {type(options).__name__}"
            )
        return replace(options, **keywords) if keywords else options


# --- the checks: each reads one field, raises a LapsimError naming it, stores it normalized ---


def _set(options: MethodOptions, name: str, value: Any) -> None:
    object.__setattr__(options, name, value)  # a frozen dataclass, while it is being made


def _shown(value: Any) -> str:
    """A value as the error messages show it: NumPy scalars as plain numbers."""
    if isinstance(value, Integral) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, Real) and not isinstance(value, bool):
        return repr(float(value))
    return repr(value)


def _number(options: MethodOptions, name: str, unit: str = "", *, zero_ok: bool = False) -> None:
    """A finite number > 0 (>= 0 with ``zero_ok``), stored as a float; None stays None."""
    value = getattr(options, name)
    if value is None:
        return
    where = f"{options.method} option {name} must be"
    if isinstance(value, bool) or not isinstance(value, Real):
        raise LapsimError(f"{where} a number{f' in {unit}' if unit else ''}, got {value!r}")
    out = float(value)
    if not (math.isfinite(out) and (out >= 0.0 if zero_ok else out > 0.0)):
        raise LapsimError(
            f"{where} {'>=' if zero_ok else '>'} 0{f' {unit}' if unit else ''}, got {_shown(value)}"
        )
    _set(options, name, out)


def _integer(options: MethodOptions, name: str, least: int, note: str = "") -> None:
    """A whole number >= ``least``, stored as an int; None stays None."""
    value = getattr(options, name)
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, Integral) or value < least:
        raise LapsimError(
            f"{options.method} option {name} must be an integer >= {least}{note}, "
            f"got {_shown(value)}"
        )
    _set(options, name, int(value))


def _choice(options: MethodOptions, name: str, choices: Sequence[str]) -> None:
    value = getattr(options, name)
    if not isinstance(value, str) or value not in choices:
        raise LapsimError(
            f"{options.method} option {name} must be one of {', '.join(choices)}, got {value!r}"
        )


def _flag(options: MethodOptions, name: str) -> None:
    value = getattr(options, name)
    if not isinstance(value, bool):
        raise LapsimError(f"{options.method} option {name} must be True or False, got {value!r}")


# --- the methods' options ----------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class CenterlineOptions(MethodOptions):
    """``centerline`` takes no options."""

    method: ClassVar[str] = "centerline"


@dataclass(frozen=True, slots=True, kw_only=True)
class ShortestOptions(MethodOptions):
    """``shortest`` takes no options; its OSQP settings are the Python-only ``solver``."""

    method: ClassVar[str] = "shortest"
    api_keywords: ClassVar[tuple[str, ...]] = ("solver",)


@dataclass(frozen=True, slots=True, kw_only=True)
class MincurvOptions(MethodOptions):
    """Options of ``mincurv``; its Clarabel settings are the Python-only ``solver``.

    Attributes
    ----------
    iterations : int
        Most re-linearizations (QP solves), >= 1. Two to five are enough on most bundled
        circuits at the default ``tol``; where the line moves by metres for several iterations
        before it settles (Norisring 8, Austin and Shanghai up to 7) the default allows for it.
    tol : float
        Converged when, after a full step, the largest difference between the linearized
        curvature and that of the spline through the new points is below this, > 0. [1/m]
    step : float, optional
        Optimize on about one gate per ``step`` (coarser than the track's step: a smaller QP);
        the line is the spline through those points, cut with every gate and pushed smoothly
        inside the bounds where it bulges out between them. Default: every gate. [m]
    """

    method: ClassVar[str] = "mincurv"
    api_keywords: ClassVar[tuple[str, ...]] = ("solver",)

    iterations: int = 10
    tol: float = 1e-3
    step: float | None = None

    def __post_init__(self) -> None:
        _integer(self, "iterations", 1)
        _number(self, "tol", "1/m")
        _number(self, "step", "m")


@dataclass(frozen=True, slots=True, kw_only=True)
class GatesOptions(MethodOptions):
    """Options of ``gates`` (``docs/methods/gates.md``).

    Attributes
    ----------
    gate_step : float, optional
        Spacing of the design gates, default 10 m on a circuit and 2 m on an FS course. [m]
    starts : sequence of str or str
        Start lines, some of ``"centre"``, ``"inside"``, ``"outside"``, ``"mincurv"`` (a
        comma-separated string is accepted); stored as a tuple without repeats.
    max_iter : int
        Most iterations per start, >= 0.
    tol : float
        Converged when the relative lap-time gain stays <= tol for 5 iterations, or when no
        step gains and the smallest step would gain at most tol of the lap time even to
        first order, > 0. [-]
    step_tol : float
        The smallest step the line search tries: the largest move of a gate, > 0. [-]
    max_time : float, optional
        Wall-clock budget for all starts together; a start not begun by then is skipped. [s]
    direction : {"lbfgs", "gradient"}
        Search direction (see ``docs/methods/gates.md``).
    distinct_tol : float
        Lines closer than this everywhere are the same local minimum. [m]
    smoothing : float, optional
        Smoothing length of the descent metric (see ``docs/methods/gates.md``), >= 0;
        default two design-gate spacings. [m]
    workers : int, optional
        Threads running the starts, >= 1 (at most one per start is used); default
        ``min(len(starts), os.cpu_count())``. 1 runs them one after the other. The result
        does not depend on it (``max_time`` aside).
    """

    method: ClassVar[str] = "gates"

    gate_step: float | None = None
    starts: Sequence[str] = STARTS
    max_iter: int = 1000
    tol: float = 1e-7
    step_tol: float = 1e-4
    max_time: float | None = None
    direction: Direction = "lbfgs"
    distinct_tol: float = 0.5
    smoothing: float | None = None
    workers: int | None = None

    def __post_init__(self) -> None:
        _number(self, "gate_step", "m")
        starts = self.starts
        if isinstance(starts, str):
            starts = tuple(s.strip() for s in starts.split(",") if s.strip())
        starts = tuple(starts) if isinstance(starts, Iterable) else (starts,)
        if not starts or any(s not in STARTS for s in starts):
            raise LapsimError(
                f"gates option starts must name some of {', '.join(STARTS)}, got {starts!r}"
            )
        _set(self, "starts", tuple(dict.fromkeys(starts)))
        _integer(self, "max_iter", 0)
        _number(self, "tol")
        _number(self, "step_tol")
        _number(self, "max_time", "s")
        _choice(self, "direction", DIRECTIONS)
        _number(self, "distinct_tol", "m")
        _number(self, "smoothing", "m", zero_ok=True)
        _integer(self, "workers", 1, " (1 = one start after the other)")


@dataclass(frozen=True, slots=True, kw_only=True)
class MintimeOptions(MethodOptions):
    """Options of ``mintime``.

    Attributes
    ----------
    model : {"point_mass", "load_transfer"}
        The vehicle model, see :mod:`lapsim.optimize.ocp_models`.
    step : float, optional
        Station spacing of the optimization grid; default 2 m (point mass) or 3 m (load
        transfer) on circuits, a quarter of that on Formula Student courses (see
        :func:`lapsim.optimize.mintime.default_grid_step`). [m]
    warm_start : {"mincurv", "centerline"}
        The starting line; its simulated speed profile is the starting speed.
    gears : {"driver", "optimal"}
        Whose gear schedule the optimal control drives and the lap simulation of its line
        uses (:data:`GEAR_SOURCES`): the driver model's gear choice, or the least-time
        schedule of the exact dynamic programme (``lapsim optimize --gears optimal``).
    max_rounds : int
        Most rounds of optimal control, lap simulation of its line and the schedule from that
        lap, per model, >= 1 (see :func:`lapsim.optimize.mintime.optimize_mintime`).
    max_iter : int
        IPOPT iteration limit (every round of both stages of the load-transfer model
        together), >= 0; stopping there gives status ``"max_iterations"``.
    tol : float
        IPOPT's convergence tolerance, > 0. [-]
    verbose : bool
        Show IPOPT's own output (silenced by default).
    """

    method: ClassVar[str] = "mintime"

    model: Model = "point_mass"
    step: float | None = None
    warm_start: WarmStart = "mincurv"
    gears: str = "driver"
    max_rounds: int = 6
    max_iter: int = 1000
    tol: float = 1e-6
    verbose: bool = False

    def __post_init__(self) -> None:
        _choice(self, "model", MODELS)
        _number(self, "step", "m")
        _choice(self, "warm_start", WARM_STARTS)
        _choice(self, "gears", tuple(GEAR_SOURCES))
        _integer(self, "max_rounds", 1)
        _integer(self, "max_iter", 0)
        _number(self, "tol")
        _flag(self, "verbose")


#: Each method's options class.
OPTION_CLASSES: dict[str, type[MethodOptions]] = {
    cls.method: cls
    for cls in (CenterlineOptions, ShortestOptions, MincurvOptions, GatesOptions, MintimeOptions)
}
