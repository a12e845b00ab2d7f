"""Small file-system helpers shared by the numba cache set-up and the warm-up (no heavy
imports: the warm-up's check runs on every command)."""

from __future__ import annotations

import os
from pathlib import Path


def writable(folder: Path) -> bool:
    """Whether ``folder`` can be written, or created in its nearest existing parent."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            return False
        probe = probe.parent
    return probe.is_dir() and os.access(probe, os.W_OK | os.X_OK)
