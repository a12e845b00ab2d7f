"""typer's check of option values, without pydantic for the plain ones.

typer (0.29) checks every option value through a pydantic ``TypeAdapter`` built on first use,
even a text option's (it returns the text as it is) and a flag that is not given: importing
pydantic and building the adapters is about 40 % of the processor time of a command that ends
with a usage error. lapsim's commands take their values as text and check them themselves
(:mod:`lapsim.cli.options`), so :func:`install` gives typer a plain check for text options
(``str``, a list of ``str``) and flags: the very values typer's adapters return (the text, a
list of the texts, the flag's bool); any other value, and every other type (numbers,
choices, paths), goes to typer's own check as before.

It relies on two names inside typer (``typer.core.build_runtime_param`` and
``typer._coercion.RuntimeParam``); with a typer that lacks them it installs nothing and typer
checks every value itself.
"""

from __future__ import annotations

import typing
from typing import Any


def _plain(descriptor: Any) -> bool:
    """Whether typer's check of this parameter returns a command-line value as it is."""
    info = descriptor.parameter_info
    if descriptor.file_annotation is not None or getattr(info, "parser", None) is not None:
        return False
    annotation = descriptor.annotation
    if annotation is str or annotation is bool:
        return True
    return typing.get_origin(annotation) is list and typing.get_args(annotation) == (str,)


def install() -> bool:
    """Give typer the plain check of text options and flags (see the module's text); returns
    whether it is in place."""
    try:
        from typer import _coercion, core
    except ImportError:
        return False
    build = getattr(core, "build_runtime_param", None)
    runtime_param = getattr(_coercion, "RuntimeParam", None)
    if build is None or runtime_param is None:
        return False
    if getattr(build, "lapsim_plain", False):
        return True
    typer_check = build

    class Plain(runtime_param):  # type: ignore[misc, valid-type]
        """Text as it is, a list of texts as a list, a bool flag as its bool; anything else
        through typer's own check."""

        def _coerce_value(self, value: Any, param: Any, ctx: Any) -> Any:
            annotation: Any = self.annotation
            if isinstance(value, str) and annotation is str:
                return value
            if isinstance(value, bool) and annotation is bool:
                return value
            texts = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
            if texts and typing.get_origin(annotation) is list:
                return list(value)
            return typer_check(param.type_descriptor)._coerce_value(value, param=param, ctx=ctx)

    def plain_or_typer(descriptor: Any) -> Any:
        if _plain(descriptor):
            return Plain(parameter_info=descriptor.parameter_info, annotation=descriptor.annotation)
        return typer_check(descriptor)

    plain_or_typer.lapsim_plain = True  # type: ignore[attr-defined]
    core.build_runtime_param = plain_or_typer
    return True
