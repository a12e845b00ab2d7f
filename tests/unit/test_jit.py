"""lapsim._jit: numba is loaded by the kernels, never by the car's model."""

from __future__ import annotations

import subprocess
import sys


def test_the_cars_model_imports_no_numba():
    """The suspension model's wheel-travel kernel lives in :mod:`lapsim.vehicle.travel`,
    imported when a lap first asks for it: validating a car (a usage error in a car file,
    ``lapsim cars``) never loads numba."""
    code = "import sys, lapsim.vehicle.config; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
