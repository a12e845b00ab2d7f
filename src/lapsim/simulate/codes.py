"""The codes of the lap simulation, with their names: what limits the car at a point, and how a
lap ended. Integer enums, so that the compiled kernel uses them as they are (numba compiles
``Limit.POWER`` to its number) and an array of codes reads back by name."""

from __future__ import annotations

from enum import IntEnum


class Limit(IntEnum):
    """What limits the car at a point of the lap (:attr:`LapResult.limit`)."""

    CORNERING = 0  # the tyres at the speed bound, or coasting to it
    TRACTION = 1  # the driven wheels at their grip
    POWER = 2  # the engine's full-load torque (or the torque still building up)
    REV = 3  # the rev limiter
    BRAKING = 4  # braking for a later point
    SHIFT = 5  # a gear change in progress (no drive torque)
    DRIVER = 6  # a human driver's pedal rates or pedal change (lapsim.simulate.driver)

    @property
    def label(self) -> str:
        """The name in outputs (``lap.csv``'s ``limit`` column, the summary's shares)."""
        return LIMIT_LABELS[self]


LIMIT_LABELS = {
    Limit.CORNERING: "cornering",
    Limit.TRACTION: "traction",
    Limit.POWER: "power",
    Limit.REV: "rev limit",
    Limit.BRAKING: "braking",
    Limit.SHIFT: "shift",
    Limit.DRIVER: "driver",
}


class Status(IntEnum):
    """How a simulated lap ended."""

    OK = 0
    STALLED = 1  # the car could not move at some point
    NOT_PERIODIC = 2  # a flying lap whose start state still changed after the most passes
