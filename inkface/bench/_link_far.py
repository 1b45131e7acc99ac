"""The far end of ``inkface bench link``: the emulated line and a receiver, in a process of
their own, as on another machine.

In one process the sender's real-time loop, the line and the receiver share one GIL and
wake each other late: on a 2-core VM that put 50-90 ms hiccups into a 100 ms latency
budget. Here the line's end and the receiver are one: each datagram enters the line
model (``inkface.bench.linkemu.LinkModel``) at its kernel receive timestamp, i.e. when the
sender sent it, and the receiver sleeps until the line delivers it, then decodes it, as a
receiver on the far side of a real line wakes when the bytes come in. A relay thread in
between (``LinkRelay``) would add two wake-ups of its own (reading, forwarding) that no
real line has: on a loaded 2-core VM each comes 50-100 ms late for a few % of the
datagrams. Two threads on two CPUs wait for each delivery, and the first awake takes it
(``_Receiver``). This file knows how to run the far end and bring back what it saw; the
figures are computed by ``inkface.bench.link``.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import socket
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from inkface.bench.linkemu import (
    LinkConfig,
    LinkModel,
    LinkStats,
    enable_timestamps,
    receive_stamped,
)
from inkface.protocol import InkfaceError

__all__ = ["FarEnd", "FarEndResult"]

_START_S = 60.0  # a cold interpreter importing numpy on a loaded machine
_DRAIN_S = 3.0  # after the sender is done: what is still on the line arrives
_IDLE_S = 0.02  # the receiver's poll period (gap timeouts) when nothing is on the line


@dataclass(frozen=True)
class FarEndResult:
    frames: dict[int, tuple[tuple[int, ...], float]]
    """clock -> (codes, the receiver's latency estimate in ms) of every decoded frame."""
    arrivals: dict[int, float]
    """clock -> wall time (s) at which the frame was decoded."""
    counters: dict[str, int]
    """The ReceiverSession's counters."""
    link: LinkStats
    late: dict[int, float] = field(default_factory=dict)
    """clock -> how late (s) this thread took the frame's datagram off the line: its own
    wake-up lateness, what a busy machine adds on the receiving side."""


class _Receiver:
    """The line's far end and a ReceiverSession on one loopback socket, recording what it
    decodes.

    Two threads, each pinned to its own CPU where there are two, share the work under one
    lock: whichever wakes first at the line's deadline delivers. A timer fires on the CPU
    it was armed on, so one thread waits out every stall of that (virtual) CPU, 50-100 ms
    on a busy VM; a real datagram's interrupt wakes the receiver wherever a CPU runs."""

    def __init__(self, link: LinkConfig, key: bytes | None) -> None:
        from inkface.protocol import ReceiverSession, ReplayGuard

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        enable_timestamps(self.sock)
        self.line = LinkModel(link)
        self.guard = ReplayGuard(key, clock=time.time) if key else None
        self.session = ReceiverSession(verifier=self.guard)
        self.frames: dict[int, tuple[tuple[int, ...], float]] = {}
        self.arrivals: dict[int, float] = {}
        self.late: dict[int, float] = {}
        self.stop = threading.Event()
        self._lock = threading.Lock()
        self._threads = [
            threading.Thread(target=self._run, args=(cpu,), name="bench-receiver", daemon=True)
            for cpu in _cpus(2)
        ]

    def start(self) -> None:
        for thread in self._threads:
            thread.start()

    def join(self, timeout: float) -> None:
        for thread in self._threads:
            thread.join(timeout)

    def _run(self, cpu: int | None) -> None:
        if cpu is not None:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, {cpu})  # this thread only (Linux)
        while not self.stop.is_set():
            with self._lock:
                deadline = self.line.next_deadline()
            wait = _IDLE_S if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                readable, _, _ = select.select([self.sock], [], [], wait)
                with self._lock:
                    if readable:
                        self._offer()
                    self._deliver()
            except (OSError, ValueError):  # the socket was closed
                return

    def _offer(self) -> None:
        """Every datagram waiting in the socket onto the line, at the time it was sent."""
        for _ in range(256):
            try:
                data, sent = receive_stamped(self.sock, 2048)
            except BlockingIOError:
                return
            self.line.offer(data, sent)

    def _deliver(self) -> None:
        """Decode what the line has delivered by now (or let the session time out gaps)."""
        from inkface.protocol import FrameReceived

        due, woke = [], time.monotonic()
        while (at := self.line.next_deadline()) is not None and at <= woke:
            due += [(data, woke - at) for data in self.line.poll(at)]
        now = time.time()
        events = [(e, late) for data, late in due for e in self.session.receive_datagram(data, now)]
        for event, late in events or [(e, 0.0) for e in self.session.poll(now)]:
            if isinstance(event, FrameReceived):
                self.frames[event.clock] = (event.codes, event.latency_ms)
                self.arrivals[event.clock] = now
                self.late[event.clock] = late

    @property
    def idle(self) -> bool:
        with self._lock:
            return self.line.next_deadline() is None


def _cpus(count: int) -> list[int | None]:
    """``count`` distinct CPUs this process may run on, or as many Nones where it can't
    pin threads (then the scheduler places them)."""
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(allowed) < count or not hasattr(os, "sched_setaffinity"):
        return [None] * count
    return list(allowed[:count])


def _serve(link: LinkConfig, key: bytes | None, commands: BinaryIO, replies: BinaryIO) -> None:
    receiver = _Receiver(link, key)
    receiver.start()
    try:
        pickle.dump(receiver.sock.getsockname()[:2], replies)
        replies.flush()
        expected = int(pickle.load(commands))  # the sender is done: this many frames went out
        deadline = time.monotonic() + _DRAIN_S
        while time.monotonic() < deadline:
            if len(receiver.frames) >= expected and receiver.idle:
                break
            time.sleep(0.02)
        time.sleep(0.05)
    finally:
        receiver.stop.set()
        receiver.join(timeout=2)
        receiver.sock.close()
    counters = asdict(receiver.session.counters)
    pickle.dump(
        FarEndResult(
            receiver.frames, receiver.arrivals, counters, receiver.line.stats, receiver.late
        ),
        replies,
    )
    replies.flush()


def main() -> None:
    """``python -m inkface.bench._link_far``: (LinkConfig, key) pickled on stdin."""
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
            [sys.executable, "-m", "inkface.bench._link_far"],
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
    from inkface.bench._link_far import main as _main

    _main()
