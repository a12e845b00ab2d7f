"""lapsim: lap-time simulation and racing-line optimization.

The public facade is small and imports lazily, so that ``import lapsim`` (and the command line)
stays quick to start; importing it compiles nothing. A call compiles only what it runs, on its
first use after an install (numba keeps the machine code in its cache, :mod:`lapsim._jit`);
``lapsim warmup`` compiles every method's kernels ahead (:mod:`lapsim.warmup`):

>>> import lapsim
>>> track = lapsim.load_track("Monza")
>>> car = lapsim.load_vehicle("subaru-wrx-sti-2010")
>>> lap = lapsim.simulate_lap(track, car)
>>> 150.0 < lap.lap_time < 165.0
True
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "load_track": ("lapsim.io.track_catalog", "load_track"),
    "Track": ("lapsim.track.track", "Track"),
    "Path": ("lapsim.track.path", "Path"),
    "load_vehicle": ("lapsim.io.vehicle_files", "load_vehicle"),
    "Vehicle": ("lapsim.vehicle.config", "Vehicle"),
    "simulate_lap": ("lapsim.simulate.lap", "simulate_lap"),
    "optimize_line": ("lapsim.optimize.api", "optimize_line"),
    "LineResult": ("lapsim.optimize.result", "LineResult"),
    "LapResult": ("lapsim.simulate.result", "LapResult"),
    "LapsimError": ("lapsim.errors", "LapsimError"),
    "ConfigError": ("lapsim.errors", "ConfigError"),
    "TrackError": ("lapsim.errors", "TrackError"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'lapsim' has no attribute {name!r}") from None
    value = getattr(import_module(module), attr)
    globals()[name] = value
    return value
