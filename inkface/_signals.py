"""SIGINT/SIGTERM for the command-line shells: a clean stop, or Ctrl-C's KeyboardInterrupt.

This file knows signal handlers; the daemons themselves only have a ``stop()``, and the
one-shot commands (``render``, ``track``) clean up in their ``with`` blocks and
``finally`` clauses, which a KeyboardInterrupt runs (a sink aborts: its partial file goes).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import CodeType, FrameType

__all__ = [
    "Terminated",
    "defer_signals_in",
    "interrupt_on_signals",
    "raise_if_interrupted",
    "stop_on_signals",
]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: list[int] = []
"""Signals ``interrupt_on_signals`` raised for (cleared when its block is left)."""
_DEFERRED_IN: set[CodeType] = set()
"""Where a signal must not raise (``_deferred_in``, filled on first use)."""
_RETRY_S = 0.02


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised the way Ctrl-C raises KeyboardInterrupt (``signum`` says which)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def stop_on_signals(stop: Callable[[], None]) -> Iterator[None]:
    """SIGINT and SIGTERM call ``stop`` while inside, then the old handlers come back.

    Signal handlers can only be set from the main thread; elsewhere (a test calling the
    CLI from a worker thread) this is a no-op.
    """

    def handler(signum: int, frame: object) -> None:
        stop()

    with _handling(handler):
        yield


@contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """SIGTERM (and SIGINT) raise KeyboardInterrupt (``Terminated``) while inside.

    So ``kill PID`` cleans up as Ctrl-C does: every ``with`` block and ``finally`` on the
    way out runs (a sink's ``abort()`` removes its partial file). Only the first signal
    raises; later ones are ignored while that one unwinds, so a second ``kill`` cannot
    cut the clean-up short. Main thread only, as ``stop_on_signals``.

    A signal that lands while an encoder is calling back into the file object it writes
    through (``_deferred_in``) is sent again ``_RETRY_S`` later rather than raised there;
    loops also call ``raise_if_interrupted()`` once per step, in case C code swallowed one.
    """
    raised = False
    deferred = _deferred_in()

    def handler(signum: int, frame: object) -> None:
        nonlocal raised
        if raised:
            return
        if _inside(frame, deferred):
            retry = threading.Timer(_RETRY_S, os.kill, (os.getpid(), signum))
            retry.daemon = True
            retry.start()
            return
        raised = True
        _received.append(signum)
        raise _interrupt(signum)

    try:
        with _handling(handler):
            yield
    finally:
        _received.clear()


def raise_if_interrupted() -> None:
    """Raise the KeyboardInterrupt (or ``Terminated``) of a signal that came inside
    ``interrupt_on_signals`` again, in case the code it was first raised in swallowed it."""
    if _received:
        raise _interrupt(_received[0])


def defer_signals_in(*functions: Callable[..., object]) -> None:
    """Inside these functions (and what they call) ``interrupt_on_signals`` does not
    raise: the signal is taken a moment after they return. For writing one frame of an
    output (encode, then mux its packets): interrupted between the two, the packets are
    lost, and losing the first ones (the key frame) leaves a video with no frame at all."""
    _deferred_in().update(function.__code__ for function in functions)


def _deferred_in() -> set[CodeType]:
    """Where a signal must not raise: an encoder (PyAV, from C) calling back into the file
    object it writes through (``protocol.GuardedFile``). An exception there is swallowed
    by the C side and leaves the container half-written; the signal is sent again a
    moment later instead. (Imported here, not at the top: ``--help`` loads no numpy.)"""
    if not _DEFERRED_IN:
        from inkface.protocol import GuardedFile

        methods = (GuardedFile.write, GuardedFile.seek, GuardedFile.tell)
        _DEFERRED_IN.update(method.__code__ for method in methods)
    return _DEFERRED_IN


def _inside(frame: object, codes: set[CodeType]) -> bool:
    """Whether the interrupted Python frame, or one of its callers, runs one of ``codes``."""
    current = frame if isinstance(frame, FrameType) else None
    while current is not None:
        if current.f_code in codes:
            return True
        current = current.f_back
    return False


def _interrupt(signum: int) -> KeyboardInterrupt:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


@contextmanager
def _handling(handler: Callable[[int, object], None]) -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in _SIGNALS}
    for sig in previous:
        signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
