"""The racing-line methods by name and the options each takes, without importing them.

The command line checks ``--method`` and ``--option`` against these before any work (the
methods' modules take a while to import); :func:`lapsim.optimize.api.optimize_line` checks
the same, and a test keeps :data:`OPTIONS` equal to the methods' own signatures.
"""

from __future__ import annotations

from typing import Any

from lapsim.errors import LapsimError

#: method name -> (module, function); every function takes (track, vehicle, *, margin,
#: progress, **options) and returns a LineResult.
METHODS: dict[str, tuple[str, str]] = {
    "centerline": ("lapsim.optimize.api", "centerline"),
    "shortest": ("lapsim.optimize.qp", "shortest"),
    "mincurv": ("lapsim.optimize.qp", "mincurv"),
    "gates": ("lapsim.optimize.gates", "optimize_gates"),
    "mintime": ("lapsim.optimize.mintime", "optimize_mintime"),
}
METHOD_NAMES = tuple(METHODS)

#: The keyword options of each method, beyond ``margin`` and ``progress``.
OPTIONS: dict[str, tuple[str, ...]] = {
    "centerline": (),
    "shortest": (),
    "mincurv": ("iterations", "tol", "step"),
    "gates": ("gate_step", "starts", "max_iter", "tol", "step_tol", "max_time", "direction",
              "distinct_tol", "smoothing", "workers"),
    "mintime": ("model", "step", "warm_start", "max_iter", "tol", "verbose"),
}


def check_method(method: str) -> None:
    """Raise :class:`LapsimError` unless ``method`` is one of :data:`METHODS`."""
    if method not in METHODS:
        raise LapsimError(f"unknown optimization method {method!r}; expected one of "
                          f"{', '.join(METHODS)}")


def check_options(method: str, options: dict[str, Any], *, where: str = "option") -> None:
    """Raise :class:`LapsimError` naming the valid keys if ``options`` has a key that
    ``method`` does not take."""
    check_method(method)
    valid = OPTIONS[method]
    unknown = [key for key in options if key not in valid]
    if unknown:
        takes = f"it takes {', '.join(valid)}" if valid else "it takes no options"
        raise LapsimError(f"{where} {unknown[0]!r} is not an option of method {method!r}; "
                          f"{takes}")
