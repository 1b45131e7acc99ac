"""SIGINT/SIGTERM for the command-line shells: a clean stop, or Ctrl-C's KeyboardInterrupt.

This file knows signal handlers; the daemons themselves only have a ``stop()``, and the
one-shot commands (``render``, ``track``) clean up in their ``with`` blocks and
``finally`` clauses, which a KeyboardInterrupt runs (a sink aborts: its partial file goes).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["Terminated", "interrupt_on_signals", "stop_on_signals"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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
    """
    raised = False

    def handler(signum: int, frame: object) -> None:
        nonlocal raised
        if raised:
            return
        raised = True
        raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)

    with _handling(handler):
        yield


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
