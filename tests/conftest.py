"""Shared fixtures: simple cars for hand-computed physics, paths with analytic geometry."""

from __future__ import annotations

import signal
from pathlib import Path as FsPath

import numpy as np
import pytest

from lapsim.io.vehicle_files import load_vehicle
from lapsim.track.path import Path

DATA = FsPath(__file__).parent / "data"
GRAVITY = 9.80665


def point_mass_car(*overrides: str):
    """The constant-friction test car, with ``key=value`` overrides."""
    return load_vehicle(DATA / "point_mass_car.toml", overrides=list(overrides))


def circle_path(radius: float, n: int = 720) -> Path:
    """A closed circle of ``radius`` driven counter-clockwise, exact curvature 1/R."""
    theta = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return Path.from_arrays(
        radius * np.cos(theta), radius * np.sin(theta), np.full(n, 1.0 / radius), closed=True
    )


def straight_path(length: float, step: float = 1.0) -> Path:
    """An open straight of ``length`` along +x."""
    n = int(round(length / step)) + 1
    x = np.linspace(0.0, length, n)
    return Path.from_arrays(x, np.zeros(n), np.zeros(n), closed=False)


@pytest.fixture
def sigint_raises_keyboard_interrupt():
    """Python's own SIGINT handler during the test. A process started with SIGINT ignored (a
    background job of a non-interactive shell, ``nohup``) has none, and then neither
    ``os.kill(pid, SIGINT)`` nor ``_thread.interrupt_main()`` raises KeyboardInterrupt."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
