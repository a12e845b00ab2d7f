"""lapsim._jit: kernels compiled on their first call."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from lapsim import _jit


@_jit.njit_when_called(cache=False)
def _scaled_sum(values, factor):
    total = 0.0
    for v in values:
        total += v * factor
    return total


def test_a_kernel_compiled_when_called_gives_what_its_python_gives():
    values = np.array([1.0, 2.5, -4.0])
    assert _scaled_sum(values, 2.0) == _scaled_sum.py_func(values, 2.0) == -1.0
    assert _scaled_sum.__name__ == "_scaled_sum" and _scaled_sum.__doc__ is None


def test_the_cars_model_imports_no_numba():
    """The suspension model's wheel-travel kernel is compiled when a lap first asks for it:
    validating a car (a usage error in a car file, ``lapsim cars``) never loads numba."""
    code = "import sys, lapsim.vehicle.config; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
