"""Tasks for the Dask tests that misbehave on purpose. A module of its own that imports
nothing heavy: a Dask worker restarted after a crash imports it again before its next task."""

from __future__ import annotations

import os
import time


def square_or_die(index: int) -> int:
    """``index ** 2``; task 2 kills the worker process it runs in, task 5 raises."""
    if index == 2:
        os._exit(3)
    if index == 5:
        raise ValueError("not a task's way")
    return index * index


def slow_square(index: int) -> int:
    """``index ** 2`` after 50 ms."""
    time.sleep(0.05)
    return index * index
