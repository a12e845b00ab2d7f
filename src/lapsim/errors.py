"""Exception and warning types of lapsim.

Every error raised on bad user input is a :class:`LapsimError`; the command line turns it into
a one-line message and a non-zero exit code. A message may quote what the user wrote (a file
name, a car name, a ``--set`` value), so ``str()`` of a LapsimError is made safe for a
terminal: control characters (ESC, newlines, ...) are shown escaped, never sent as they are.

>>> str(TrackError("bad\\x1b[31mname.csv: oops\\nnext line"))
'bad\\\\x1b[31mname.csv: oops\\\\nnext line'
"""

from __future__ import annotations

import re

# C0 and C1 controls, DEL, and the Unicode line/paragraph separators and bidirectional
# overrides: none of them may reach a terminal from a message.
_UNSAFE = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def terminal_safe(text: str) -> str:
    """``text`` with every control character escaped (``\\x1b``, ``\\n``, ``\\u202e``).

    >>> terminal_safe("car\\tname")
    'car\\\\tname'
    """
    return _UNSAFE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)


class LapsimError(Exception):
    """Base class of every error lapsim raises on purpose; ``str()`` is one safe line."""

    def __str__(self) -> str:
        return terminal_safe(super().__str__())


class ConfigError(LapsimError, ValueError):
    """A vehicle or run configuration is invalid (names the file, key, value and expectation)."""


class TrackError(LapsimError, ValueError):
    """A track file or track geometry is invalid (names the file and the row or distance)."""


class SimulationError(LapsimError, RuntimeError):
    """The lap simulation cannot run on the given inputs."""


class ConvergenceWarning(UserWarning):
    """An iterative solve stopped before reaching its tolerance."""
