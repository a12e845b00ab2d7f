"""Racing-line optimization.

Methods (all through :func:`lapsim.optimize.api.optimize_line`; the models of the first three
in ``docs/methods/``):

- ``centerline``: the track's reference line, the baseline;
- ``shortest``: the shortest path through the gates (a QP);
- ``mincurv``: the minimum-curvature line (a QP, re-linearized until the curvature error is small);
- ``gates``: lambda per gate as design variables, lap time from the lap simulation, gradient
  descent with an Armijo line search, multi-start;
- ``mintime``: minimum-lap-time optimal control with CasADi and IPOPT.

Each method's options are a frozen object of :mod:`lapsim.optimize.options`, its figures a
record of :mod:`lapsim.optimize.diagnostics`, and ``LineResult.status`` a
:class:`~lapsim.optimize.result.LineStatus`.
"""
