"""Small file-system helpers shared by the numba cache set-up, the warm-up and the cached
listings of the command line (no heavy imports: they run on every command)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def writable(folder: Path) -> bool:
    """Whether ``folder`` can be written, or created in its nearest existing parent."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            return False
        probe = probe.parent
    return probe.is_dir() and os.access(probe, os.W_OK | os.X_OK)


def user_cache_dir() -> Path:
    """The user's cache folder: ``$XDG_CACHE_HOME``, else ``~/.cache``."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")


def cache_file(name: str, package_dir: Path = _PACKAGE_DIR) -> Path | None:
    """Where lapsim keeps its file ``name`` (e.g. ``"warmup"``: ``lapsim-warmup.json``) for
    this install, beside numba's cache: under ``NUMBA_CACHE_DIR`` if set, else in the
    package's ``__pycache__`` if writable, else in the user's cache folder; None if none of
    them can be written. Shared folders tell installs apart by a hash of the package's path."""
    tag = hashlib.sha1(str(package_dir).encode()).hexdigest()[:12]
    user = os.environ.get("NUMBA_CACHE_DIR")
    candidates = [Path(user) / f"lapsim-{name}-{tag}.json"] if user else []
    candidates += [
        package_dir / "__pycache__" / f"lapsim-{name}.json",
        user_cache_dir() / "lapsim" / f"{name}-{tag}.json",
    ]
    return next((c for c in candidates if writable(c.parent)), None)


def module_stamps(package_dir: Path = _PACKAGE_DIR, *, data: bool = False) -> list[str]:
    """``path:size:mtime`` of every module of the package (and, with ``data``, of every file
    of its ``data`` folder), sorted: what a cache of their results depends on."""
    stamps = []
    for root, dirs, files in os.walk(package_dir):
        rel_root = os.path.relpath(root, package_dir)
        in_data = rel_root == "data" or rel_root.startswith("data" + os.sep)
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and (data or d != "data"))
        for name in sorted(f for f in files if in_data or f.endswith(".py")):
            path = os.path.join(root, name)
            st = os.stat(path)
            stamps.append(f"{os.path.relpath(path, package_dir)}:{st.st_size}:{st.st_mtime_ns}")
    return stamps
