"""The far end of ``inkface bench link``: the link emulator and a receiver, in a process of
their own, as on another machine.

In one process the sender's real-time loop, the relay and the receiver share one GIL and
wake each other late: on a 2-core VM that put 50-90 ms hiccups into a 100 ms latency
budget. This file knows how to run the far end and bring back what it saw; the figures
are computed by ``receiver.bench_link``.
"""

from __future__ import annotations

import pickle
import select
import socket
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, BinaryIO

from protocol import InkfaceError
from receiver.linkemu import LinkConfig, LinkRelay, LinkStats

__all__ = ["FarEnd", "FarEndResult"]

_START_S = 60.0  # a cold interpreter importing numpy on a loaded machine
_DRAIN_S = 3.0  # after the sender is done: what is still on the line arrives


@dataclass(frozen=True)
class FarEndResult:
    frames: dict[int, tuple[tuple[int, ...], float]]
    """clock -> (codes, the receiver's latency estimate in ms) of every decoded frame."""
    arrivals: dict[int, float]
    """clock -> wall time (s) at which the frame was decoded."""
    counters: dict[str, int]
    """The ReceiverSession's counters."""
    link: LinkStats


class _Receiver(threading.Thread):
    """A ReceiverSession on a loopback socket, recording what it decodes."""

    def __init__(self, key: bytes | None) -> None:
        super().__init__(name="bench-receiver", daemon=True)
        from protocol import ReceiverSession
        from protocol._auth import ReplayGuard

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.guard = ReplayGuard(key, clock=time.time) if key else None
        self.session = ReceiverSession(verifier=self.guard)
        self.frames: dict[int, tuple[tuple[int, ...], float]] = {}
        self.arrivals: dict[int, float] = {}
        self.stop = threading.Event()

    def run(self) -> None:
        from protocol import FrameReceived

        while not self.stop.is_set():
            try:
                data: bytes | None = self.sock.recv(2048)
            except TimeoutError:
                data = None
            except OSError:
                return
            now = time.time()
            events = (
                self.session.poll(now) if data is None else self.session.receive_datagram(data, now)
            )
            for event in events:
                if isinstance(event, FrameReceived):
                    self.frames[event.clock] = (event.codes, event.latency_ms)
                    self.arrivals[event.clock] = now


def _serve(link: LinkConfig, key: bytes | None, commands: BinaryIO, replies: BinaryIO) -> None:
    receiver = _Receiver(key)
    receiver.start()
    relay = LinkRelay(receiver.sock.getsockname(), link).start()
    try:
        pickle.dump(relay.address, replies)
        replies.flush()
        expected = int(pickle.load(commands))  # the sender is done: this many frames went out
        deadline = time.monotonic() + _DRAIN_S
        while time.monotonic() < deadline:
            if len(receiver.frames) >= expected and relay.model.next_deadline() is None:
                break
            time.sleep(0.02)
        time.sleep(0.05)
    finally:
        relay.close()
        receiver.stop.set()
        receiver.join(timeout=2)
        receiver.sock.close()
    counters = asdict(receiver.session.counters)
    pickle.dump(
        FarEndResult(receiver.frames, receiver.arrivals, counters, relay.model.stats), replies
    )
    replies.flush()


def main() -> None:
    """``python -m receiver._bench_link_far``: (LinkConfig, key) pickled on stdin."""
    commands, replies = sys.stdin.buffer, sys.stdout.buffer
    link, key = pickle.load(commands)
    _serve(link, key, commands, replies)


class FarEnd:
    """Starts the far end; ``address`` is where the sender sends; ``finish`` its results.

    A child interpreter (``python -m``), talking pickles over its stdin and stdout: unlike
    multiprocessing's spawn it works from any calling script, guarded by ``__main__`` or
    not."""

    def __init__(self, link: LinkConfig, key: bytes | None) -> None:
        self._process = subprocess.Popen(
            [sys.executable, "-m", "receiver._bench_link_far"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            cwd=Path(__file__).resolve().parents[1],
        )
        assert self._process.stdin is not None and self._process.stdout is not None
        self._commands, self._replies = self._process.stdin, self._process.stdout
        self._send((link, key))
        self.address: tuple[str, int] = self._receive(_START_S, "start")

    def finish(self, frames_sent: int) -> FarEndResult:
        self._send(frames_sent)
        result: FarEndResult = self._receive(_DRAIN_S + 10.0, "report back")
        self._process.wait(timeout=5)
        return result

    def close(self) -> None:
        if self._process.poll() is None:
            self._process.kill()
            self._process.wait(timeout=5)
        self._commands.close()
        self._replies.close()

    def _send(self, value: object) -> None:
        pickle.dump(value, self._commands)
        self._commands.flush()

    def _receive(self, timeout: float, what: str) -> Any:
        ready, _, _ = select.select([self._replies], [], [], timeout)
        try:
            if not ready:
                raise EOFError
            return pickle.load(self._replies)
        except (EOFError, pickle.UnpicklingError):
            self.close()
            raise InkfaceError(
                f"the link benchmark's receiver process did not {what} "
                f"(exit status {self._process.returncode})"
            ) from None


if __name__ == "__main__":  # run as a module: pickle the classes under their real name
    from receiver._bench_link_far import main as _main

    _main()
