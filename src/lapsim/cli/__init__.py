"""The ``lapsim`` command line: parse, check, call the API, write one whole run, exit code.

Bad input ends with a one-line ``error: ...`` on stderr and exit code 2, never a traceback;
see :mod:`lapsim.cli.entry` for every exit code.
"""

from lapsim.cli.entry import main, script

__all__ = ["main", "script"]
