"""``main()``: run a command and turn every way it can end into one line and an exit code.

=========  ==========================================================================
exit code  meaning
=========  ==========================================================================
0          done
2          bad input or usage: ``error: ...`` names the file, field, value, expectation
130        Ctrl-C or SIGTERM: what was saved, if anything, is said on stderr
1          an internal error: its type and message; ``--debug`` shows the traceback
=========  ==========================================================================
"""

from __future__ import annotations

import os
import sys

#: Longest message printed (a message quoting a huge value is cut).
MAX_MESSAGE = 2000


def one_line(text: str) -> str:
    """``text`` on one line, without control characters (nothing can drive the terminal),
    cut to :data:`MAX_MESSAGE` characters."""
    cleaned = "".join(ch if ch.isprintable() else " " for ch in str(text))
    cleaned = " ".join(cleaned.split())
    if len(cleaned) > MAX_MESSAGE:
        cleaned = cleaned[: MAX_MESSAGE - 5] + " ... "
    return cleaned.strip()


def _say(text: str) -> None:
    sys.stderr.write(one_line(text) + "\n")
    sys.stderr.flush()


def _usage_error(exc: BaseException) -> tuple[int, str] | None:
    """Exit code and message of a command-line parser error (click's, bundled in typer or
    not: recognized by its interface, not its module)."""
    code = getattr(exc, "exit_code", None)
    fmt = getattr(exc, "format_message", None)
    if not isinstance(code, int) or not callable(fmt):
        return None
    message = str(fmt() or "")
    ctx = getattr(exc, "ctx", None)
    path = getattr(ctx, "command_path", "") or "lapsim"
    name = type(exc).__name__
    if name == "NoArgsIsHelpError" or not message:
        message = "missing command"
    if name in ("NoArgsIsHelpError",) or message.lower().startswith("missing command"):
        message = (
            "missing command; expected one of simulate, optimize, sensitivity, tracks, cars, "
            "warmup "
            f"(see '{path} --help')"
        )
    else:
        message = f"{message.rstrip('.')} (see '{path} --help')"
    return (2 if code == 0 else code), message


def _debug() -> bool:
    return "--debug" in sys.argv[1:] or bool(os.environ.get("LAPSIM_DEBUG"))


def main(*, process: bool = False) -> None:
    """Run the command line on ``sys.argv`` and exit with its code.

    ``process``: this is the whole process (the ``lapsim`` script, ``python -m lapsim``), so
    signals that come after the work is done and said are ignored; in-process callers (tests)
    get their own handlers back.
    """
    from lapsim import interrupt
    from lapsim.cli import figures

    figures.workers_allowed = process
    try:
        with interrupt.catching_signals(ignore_after=process):
            code = _run()
            if code == 0 and interrupt.requested():  # a command too quick to look (tracks)
                _say(f"interrupted ({interrupt.reason()}) after the command had done its work")
                code = 130
    except KeyboardInterrupt:  # before the handlers were in place, or a third signal
        _say("interrupted: stopped without saving; the --out folder is as it was")
        sys.exit(130)
    sys.exit(code)


def _run() -> int:
    from lapsim.cli.app import build
    from lapsim.cli.running import Interrupted
    from lapsim.errors import LapsimError

    try:
        result = build(sys.argv[1:])(standalone_mode=False, prog_name="lapsim")
    except LapsimError as exc:
        _say(f"error: {exc}")
        return 2
    except Interrupted as exc:
        _say(str(exc))
        return 130
    except KeyboardInterrupt:
        raise
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        _say(f"error: {exc.strerror or exc}{where}")
        return 2
    except Exception as exc:
        usage = _usage_error(exc)
        if usage is not None:
            code, message = usage
            if code == 0:
                return 0
            _say(f"error: {message}")
            return code
        if type(exc).__name__ == "Exit":  # typer.Exit / click's Exit
            return int(getattr(exc, "exit_code", 0) or 0)
        if type(exc).__name__ == "Abort":
            _say("aborted")
            return 1
        if _debug():
            raise
        _say(
            f"error: internal error ({type(exc).__name__}: {exc}); rerun with --debug to see "
            "the traceback, and please report it"
        )
        return 1
    if isinstance(result, int) and result:
        return result
    return 0


def script() -> None:
    """Entry point of the ``lapsim`` script and of ``python -m lapsim``."""
    main(process=True)
