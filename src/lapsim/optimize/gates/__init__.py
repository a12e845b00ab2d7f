"""``gates``: the racing line as one lambda per design gate, with the lap simulation on the
spline through them as the objective, descended from several start lines (method, equations
and measured figures: ``docs/methods/gates.md``)."""

from lapsim.optimize.gates.options import DEFAULT_GATE_STEP, STARTS
from lapsim.optimize.gates.solve import optimize_gates
from lapsim.optimize.gates.starts import design_gates, start_lines
from lapsim.optimize.options import GatesOptions

__all__ = [
    "DEFAULT_GATE_STEP",
    "STARTS",
    "GatesOptions",
    "design_gates",
    "optimize_gates",
    "start_lines",
]
