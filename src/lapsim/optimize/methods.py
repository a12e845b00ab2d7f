"""The racing-line methods by name and the options each takes, without importing them.

The command line checks ``--method`` and ``--option`` against these before any work (the
methods' modules take a while to import); :func:`lapsim.optimize.api.optimize_line` checks
the same, and a test keeps :data:`OPTIONS` plus :data:`API_KEYWORDS` equal to the methods'
own signatures.
"""

from __future__ import annotations

from typing import Any

from lapsim.errors import LapsimError

#: method name -> (module, function); every function takes (track, vehicle, *, margin,
#: progress, **options) and returns a LineResult.
METHODS: dict[str, tuple[str, str]] = {
    "centerline": ("lapsim.optimize.centerline", "centerline"),
    "shortest": ("lapsim.optimize.shortest", "shortest"),
    "mincurv": ("lapsim.optimize.mincurv", "mincurv"),
    "gates": ("lapsim.optimize.gates", "optimize_gates"),
    "mintime": ("lapsim.optimize.mintime", "optimize_mintime"),
}
METHOD_NAMES = tuple(METHODS)

#: The keyword options of each method, beyond ``margin`` and ``progress``, that the command
#: line takes (``--option KEY=VALUE``).
OPTIONS: dict[str, tuple[str, ...]] = {
    "centerline": (),
    "shortest": (),
    "mincurv": ("iterations", "tol", "step"),
    "gates": ("gate_step", "starts", "max_iter", "tol", "step_tol", "max_time", "direction",
              "distinct_tol", "smoothing", "workers"),
    "mintime": ("model", "step", "warm_start", "max_iter", "tol", "verbose"),
}

#: The keyword arguments of each method's function beyond :data:`OPTIONS` that only the
#: Python API takes: objects with no text form, such as the solver settings
#: (``mincurv(..., solver=ClarabelSettings(max_iter=50))``). :func:`optimize_line
#: <lapsim.optimize.api.optimize_line>` passes them on; ``--option`` refuses them.
API_KEYWORDS: dict[str, tuple[str, ...]] = {
    "centerline": (),
    "shortest": ("solver",),
    "mincurv": ("solver",),
    "gates": (),
    "mintime": (),
}


def check_method(method: str) -> None:
    """Raise :class:`LapsimError` unless ``method`` is one of :data:`METHODS`."""
    if method not in METHODS:
        raise LapsimError(f"unknown optimization method {method!r}; expected one of "
                          f"{', '.join(METHODS)}")


def check_options(method: str, options: dict[str, Any], *, where: str = "option",
                  api: bool = False) -> None:
    """Raise :class:`LapsimError` naming the valid keys if ``options`` has a key that
    ``method`` does not take: one of its :data:`OPTIONS`, or with ``api`` also of its
    :data:`API_KEYWORDS`."""
    check_method(method)
    valid = OPTIONS[method] + (API_KEYWORDS[method] if api else ())
    unknown = [key for key in options if key not in valid]
    if unknown:
        takes = f"it takes {', '.join(valid)}" if valid else "it takes no options"
        raise LapsimError(f"{where} {unknown[0]!r} is not an option of method {method!r}; "
                          f"{takes}")
