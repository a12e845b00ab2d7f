"""The racing-line methods by name and the options each takes, without importing them.

The command line checks ``--method`` and ``--option`` against these before any work (the
methods' modules take a while to import); :func:`lapsim.optimize.api.optimize_line` builds the
same options objects. :data:`OPTIONS` and :data:`API_KEYWORDS` are read off the options classes
of :mod:`lapsim.optimize.options`, so they cannot drift from what the methods take.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from lapsim.errors import LapsimError
from lapsim.optimize.options import OPTION_CLASSES, MethodOptions

#: method name -> (module, function); every function takes (track, vehicle, *, margin,
#: progress, options, **keywords) and returns a LineResult.
METHODS: dict[str, tuple[str, str]] = {
    "centerline": ("lapsim.optimize.centerline", "centerline"),
    "shortest": ("lapsim.optimize.shortest", "shortest"),
    "mincurv": ("lapsim.optimize.mincurv", "mincurv"),
    "gates": ("lapsim.optimize.gates", "optimize_gates"),
    "mintime": ("lapsim.optimize.mintime", "optimize_mintime"),
}
METHOD_NAMES = tuple(METHODS)

#: The keyword options of each method, beyond ``margin`` and ``progress``, that the command
#: line takes (``--option KEY=VALUE``): the fields of its options class.
OPTIONS: dict[str, tuple[str, ...]] = {m: OPTION_CLASSES[m].names() for m in METHODS}

#: The keyword arguments of each method's function beyond :data:`OPTIONS` that only the
#: Python API takes: objects with no text form, such as the solver settings
#: (``mincurv(..., solver=ClarabelSettings(max_iter=50))``). :func:`optimize_line
#: <lapsim.optimize.api.optimize_line>` passes them on; ``--option`` refuses them.
API_KEYWORDS: dict[str, tuple[str, ...]] = {m: OPTION_CLASSES[m].api_keywords for m in METHODS}


def check_method(method: str) -> None:
    """Raise :class:`LapsimError` unless ``method`` is one of :data:`METHODS`."""
    if method not in METHODS:
        raise LapsimError(
            f"unknown optimization method {method!r}; expected one of {', '.join(METHODS)}"
        )


def check_options(
    method: str, options: Mapping[str, Any], *, where: str = "option", api: bool = False
) -> None:
    """Raise :class:`LapsimError` naming the valid keys if ``options`` has a key that
    ``method`` does not take: one of its :data:`OPTIONS`, or with ``api`` also of its
    :data:`API_KEYWORDS`."""
    check_method(method)
    OPTION_CLASSES[method].check_keys(options, where=where, api=api)


def build_options(
    method: str,
    keywords: Mapping[str, Any],
    options: MethodOptions | None = None,
    *,
    where: str = "option",
    api: bool = False,
) -> MethodOptions:
    """The options object of ``method`` from ``options`` (None: the defaults) and the option
    ``keywords`` on top, checked: an unknown key (see :func:`check_options`) or a bad value is
    a :class:`LapsimError`."""
    check_method(method)
    return OPTION_CLASSES[method].build(options, keywords, where=where, api=api)
