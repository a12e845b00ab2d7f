"""numba for lapsim: the decorators, with a compiled-code cache that cannot go stale.

numba's on-disk cache (``cache=True``) checks only the source file of the function it
compiled: a kernel in :mod:`lapsim.simulate` that calls a formula of :mod:`lapsim.vehicle`
would keep running the old formula after that formula changed (an edit, or an upgrade that
leaves the kernel's file alone). So lapsim's compiled code is cached in a folder of its own
per version of that code: ``numba-<key>`` where the key hashes the content of every module
with compiled code (:data:`COMPILED`). It lives in the package's ``__pycache__`` when that can
be written, else in the user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``, under
``lapsim/<install>``), else in the temporary folder; a ``NUMBA_CACHE_DIR`` set by the user
holds it instead (under ``lapsim/<install>``). Folders of older keys that lapsim made there
are removed when a new one is made. (numba has one cache folder setting for the process:
numba code of other packages run in the same process caches there too.)

Every lapsim module with compiled code imports ``njit`` and ``register_jitable`` from here.
Importing this module does not import numba: numba is loaded, and the cache folder set, when
the first function is compiled-decorated (:func:`njit`, which a kernel module calls when it
is imported). A formula decorated with :func:`register_jitable` stays the plain Python
function it is (numba's decorator returns it unchanged too) and is registered with numba when
numba is loaded, or at once if it is loaded already; so a caller of the formulas in plain
Python (loading a car, ``lapsim cars``) never imports numba.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lapsim._paths import writable

__all__ = [
    "COMPILED",
    "cache_dir",
    "load",
    "loaded",
    "njit",
    "on_first_compile",
    "register_jitable",
    "source_key",
]

_PACKAGE = Path(__file__).resolve().parent
#: The package folders whose modules are compiled (or are called by compiled code).
COMPILED = ("vehicle", "simulate", "optimize/gates")
_PREFIX = "numba-"


def source_key(package: Path = _PACKAGE) -> str:
    """A hash of the content of every module with compiled code. [-]"""
    digest = hashlib.sha1()
    for folder in COMPILED:
        for path in sorted((package / folder).glob("*.py")):
            digest.update(path.relative_to(package).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_dir(package: Path = _PACKAGE) -> Path | None:
    """The folder of this version's compiled code; None when none can be written (numba then
    keeps its own default and does not cache where it cannot write)."""
    # shared folders hold one subfolder per installed copy of lapsim, so that two copies do
    # not remove each other's code
    install = hashlib.sha1(str(package).encode()).hexdigest()[:12]
    user = os.environ.get("NUMBA_CACHE_DIR")
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    uid = os.getuid() if hasattr(os, "getuid") else 0
    temp = Path(tempfile.gettempdir()) / f"lapsim-numba-{uid}" / install
    roots = (
        [Path(user) / "lapsim" / install]
        if user
        else [package / "__pycache__", home / "lapsim" / install, temp]
    )
    key = _PREFIX + source_key(package)
    for root in roots:
        if writable(root):
            return root / key
    return None


def _prune(folder: Path) -> None:
    """Remove the folders of other keys that lapsim made beside ``folder``."""
    try:
        siblings = list(folder.parent.glob(_PREFIX + "*"))
    except OSError:
        return
    for old in siblings:
        if old != folder and old.is_dir() and len(old.name) == len(folder.name):
            shutil.rmtree(old, ignore_errors=True)


def _configure(config: Any) -> None:
    """Point numba's ``config`` at this version's cache folder (made if need be)."""
    folder = cache_dir()
    if folder is None:
        return
    if not folder.exists():
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            return
        _prune(folder)
    config.CACHE_DIR = str(folder)


_lock = threading.Lock()
_numba: Any = None  # numba, once loaded
_deferred: list[tuple[Callable[..., Any], dict[str, Any]]] = []  # formulas to register
_on_compile: list[Callable[[], None]] = []  # said once, when numba first compiles


def _register(fn: Callable[..., Any], options: dict[str, Any]) -> None:
    from numba.extending import register_jitable as register

    register(**dict(options))(fn) if options else register(fn)


def load() -> Any:
    """numba, loaded (once) with lapsim's cache folder set and every deferred formula registered."""
    global _numba
    with _lock:
        if _numba is None:
            import numba
            from numba.core import config

            _configure(config)
            for fn, options in _deferred:
                _register(fn, options)
            _deferred.clear()
            _listen_for_compiles()
            _numba = numba
        return _numba


def _listen_for_compiles() -> None:
    """Call the :func:`on_first_compile` callbacks when numba starts compiling (its
    ``numba:compile`` event, which a load from the cache does not raise)."""
    from numba.core import event

    class FirstCompile(event.Listener):
        def on_start(self, ev: Any) -> None:
            callbacks = list(_on_compile)
            _on_compile.clear()
            for callback in callbacks:
                callback()

        def on_end(self, ev: Any) -> None:
            pass

    event.register("numba:compile", FirstCompile())


def on_first_compile(callback: Callable[[], None]) -> None:
    """Call ``callback()`` once, when numba next starts compiling a function in this process
    (a kernel loaded from the cache is not compiled): the command line says then that a first
    run compiles. Imports nothing."""
    _on_compile.append(callback)


def loaded() -> bool:
    """Whether numba has been loaded for lapsim in this process."""
    return _numba is not None


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit``, with numba loaded first (see the module's text): ``@njit`` or
    ``@njit(cache=True, ...)``."""
    return load().njit(*args, **options)


def register_jitable(*args: Any, **options: Any) -> Any:
    """``numba.extending.register_jitable``, deferred until numba is loaded: ``@register_jitable``
    or ``@register_jitable(inline="always", ...)``. Returns the function itself."""

    def defer(fn: Callable[..., Any]) -> Callable[..., Any]:
        with _lock:
            if _numba is None and "numba" not in sys.modules:
                _deferred.append((fn, options))
                return fn
        _register(fn, options)  # numba is loaded: by lapsim, or by its caller's own kernels
        return fn

    if options or not args:
        return defer
    return defer(args[0])
