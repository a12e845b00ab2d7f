"""Exception and warning types of lapsim.

Every error raised on bad user input is a :class:`LapsimError`; the command line turns it into
a one-line message and a non-zero exit code.
"""

from __future__ import annotations


class LapsimError(Exception):
    """Base class of every error lapsim raises on purpose."""


class ConfigError(LapsimError, ValueError):
    """A vehicle or run configuration is invalid (names the file, key, value and expectation)."""


class TrackError(LapsimError, ValueError):
    """A track file or track geometry is invalid (names the file and the row or distance)."""


class SimulationError(LapsimError, RuntimeError):
    """The lap simulation cannot run on the given inputs."""


class ConvergenceWarning(UserWarning):
    """An iterative solve stopped before reaching its tolerance."""
