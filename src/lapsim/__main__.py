"""``python -m lapsim``: the same command line as the ``lapsim`` script."""

from lapsim.cli import main

main()
