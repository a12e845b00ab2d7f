"""Transitional alias: ``shortest`` and ``mincurv`` now live in :mod:`lapsim.optimize.shortest`
and :mod:`lapsim.optimize.mincurv`. Kept only for ``optimize/gates.py``'s mincurv start
(changed with the ``gates/`` package); delete this module then."""

from lapsim.optimize.mincurv import mincurv
from lapsim.optimize.shortest import shortest

__all__ = ["mincurv", "shortest"]
