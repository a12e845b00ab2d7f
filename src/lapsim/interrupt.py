"""Stop requests: Ctrl-C (SIGINT) and SIGTERM ask a computation to stop and keep its best result.

Inside :func:`catching_signals` a SIGINT or SIGTERM does not raise: it records a stop request,
which the long computations poll at their checkpoints (every lap simulation of ``gates``,
every re-linearization of ``mincurv``, every IPOPT iteration of ``mintime``). Each then
returns its best result so far with ``status="interrupted"``, and the caller decides what to
save. A second signal changes nothing (what the first asked for is already under way, and a
``timeout`` that sends two in a row must not lose the result); a third raises
:class:`KeyboardInterrupt` at once, for a user who really wants out.

Outside the block (or in a thread other than the main one, where Python cannot install signal
handlers) signals behave as usual: Ctrl-C raises :class:`KeyboardInterrupt`, which the
optimizers also catch. :func:`request` asks for a stop from code (a GUI button, a test).

>>> with catching_signals():
...     requested()
False
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

#: Signals that ask for a stop inside :func:`catching_signals`.
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: A signal count at which :func:`catching_signals` gives up and raises KeyboardInterrupt.
HARD_STOP_COUNT = 3


class _State:
    reason = ""  # the first signal's name or request's reason
    count = 0  # signals received since the request was cleared
    depth = 0  # nesting of catching_signals blocks


_event = threading.Event()
_lock = threading.RLock()
_state = _State()


def requested() -> bool:
    """Whether a stop has been requested (by a signal or :func:`request`)."""
    return _event.is_set()


def reason() -> str:
    """What asked for the stop (``"SIGINT"``, ``"SIGTERM"``, ...), or ``""``."""
    return _state.reason


def request(why: str = "stop requested") -> None:
    """Ask the running computation to stop; the first reason given is kept."""
    with _lock:
        if not _event.is_set():
            _state.reason = why
            _event.set()


def clear() -> None:
    """Forget a stop request (the next computation runs normally)."""
    with _lock:
        _event.clear()
        _state.reason, _state.count = "", 0


def check() -> None:
    """Raise :class:`KeyboardInterrupt` if a stop has been requested (for a loop that has no
    result worth keeping)."""
    if _event.is_set():
        raise KeyboardInterrupt(reason())


def _handler(signum: int, frame: FrameType | None) -> None:
    name = signal.Signals(signum).name
    with _lock:
        _state.count += 1
        count = _state.count
    request(name)
    if count >= HARD_STOP_COUNT:
        raise KeyboardInterrupt(f"{name} received {count} times")


@contextlib.contextmanager
def catching_signals(*, ignore_after: bool = False) -> Iterator[None]:
    """SIGINT and SIGTERM request a stop within the block instead of raising.

    Nested blocks share the outermost one's request; the outermost clears it on entry and on
    exit. In a thread other than the main thread this only tracks the nesting (signals are
    delivered to the main thread, whose handlers then apply). On leaving the outermost block
    the previous handlers come back, or, with ``ignore_after`` (a process that is about to
    exit, its work done and said), the signals are ignored from then on.
    """
    main = threading.current_thread() is threading.main_thread()
    with _lock:
        outermost = _state.depth == 0
        _state.depth += 1
    if outermost:
        clear()
    previous = {}
    if main and outermost:
        for sig in SIGNALS:
            previous[sig] = signal.signal(sig, _handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_IGN if ignore_after else old)
        with _lock:
            _state.depth -= 1
        if outermost:
            clear()
