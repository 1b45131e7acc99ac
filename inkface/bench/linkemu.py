"""A link emulator: a slow, lossy, jittery line between a sender and a receiver.

``LinkModel`` is the sans-IO core (time is passed in; seeded randomness);
``LinkRelay`` is the thin socket shell: a real UDP relay between two loopback
sockets, run in a thread. Used by ``inkface bench link`` and the impairment tests
(this kernel has no ``tc netem``, so impairments live in user space).

The line is a serial link of ``baud`` bits per second: datagrams leave in arrival
order, each occupying the line for ``bits / baud`` seconds (serialisation delay), so a
datagram waits for those ahead of it (queueing delay). This is a token bucket of rate
``baud`` whose depth is one datagram. What counts as bits: the UDP payload only by
default (``count_headers=False``: the paper's 2400-baud modem carries the parameter
bytes, not IP), or payload + 28 bytes of IPv4/UDP headers with ``count_headers=True``.
After the line: loss (probability ``loss``), extra delay uniform in
``[0, jitter_s]`` (reorders datagrams closer together than the jitter), explicit
reordering (probability ``reorder``: held back ``reorder_s``), duplication
(probability ``duplicate``: a second copy ``duplicate_s`` later). A datagram that would
wait longer than ``max_queue_s`` is dropped at the tail and counted.

A datagram enters the line when the kernel received it (``receive_stamped``: the
socket's receive timestamp, on loopback the moment it was sent), not when the relay's
thread got round to reading it: on a busy machine that thread wakes tens of ms late, and
a real line does not wait for anybody's scheduler.
"""

from __future__ import annotations

import heapq
import logging
import select
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from inkface.protocol import InkfaceError
from inkface.receiver.udp import enable_timestamps, kernel_stamp

__all__ = [
    "LinkConfig",
    "LinkError",
    "LinkModel",
    "LinkStats",
    "LinkRelay",
    "UDP_IPV4_HEADER_BYTES",
    "enable_timestamps",
    "receive_stamped",
]

logger = logging.getLogger(__name__)

UDP_IPV4_HEADER_BYTES = 28


def receive_stamped(sock: socket.socket, size: int = 65536) -> tuple[bytes, float]:
    """One datagram from ``sock`` and when it arrived, in ``time.monotonic()`` seconds: the
    kernel's receive timestamp when ``enable_timestamps`` is on (``receiver.udp``), else
    now. Raises what ``recvmsg`` raises (``BlockingIOError`` on an empty socket)."""
    data, ancillary, _, _ = sock.recvmsg(size, socket.CMSG_SPACE(16))
    now = time.monotonic()
    stamp = kernel_stamp(ancillary)
    if stamp is None:
        return data, now
    return data, now - max(time.time() - stamp, 0.0)


class LinkError(InkfaceError, ValueError):
    """A link configuration that means nothing (names the field, the value and the limit)."""


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """One direction of an emulated line."""

    baud: float = 2400.0
    """Line rate, bits per second. Default 2400 (the paper's modem)."""
    count_headers: bool = False
    """Count 28 bytes of IPv4 + UDP header per datagram against ``baud``. Default False."""
    latency_s: float = 0.0
    """Propagation delay added to every datagram (s). Default 0."""
    loss: float = 0.0
    """Probability that a datagram is lost after the line. Default 0."""
    jitter_s: float = 0.0
    """Extra delay, uniform in [0, jitter_s] per datagram (s). Default 0."""
    reorder: float = 0.0
    """Probability that a datagram is held back by ``reorder_s``. Default 0."""
    reorder_s: float = 0.05
    """How long a reordered datagram is held back (s). Default 0.05."""
    duplicate: float = 0.0
    """Probability that a datagram is delivered twice. Default 0."""
    duplicate_s: float = 0.01
    """Delay of the second copy after the first (s). Default 0.01."""
    max_queue_s: float = 2.0
    """Tail drop: a datagram that would wait longer than this for the line is dropped."""
    seed: int = 0
    """Seed of every random choice."""

    def __post_init__(self) -> None:
        for name in ("loss", "reorder", "duplicate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise LinkError(f"{name} is {value:g}, it must be a probability in 0..1")
        for name in ("latency_s", "jitter_s", "reorder_s", "duplicate_s", "max_queue_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise LinkError(f"{name} is {value:g}, it must be 0 or more (seconds)")


@dataclass(slots=True)
class LinkStats:
    offered: int = 0
    delivered: int = 0
    lost: int = 0
    queue_dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    line_bits: int = 0
    max_queue_s: float = 0.0
    queue_delays_s: list[float] = field(default_factory=list)


class LinkModel:
    """The line's schedule: ``offer(data, now)``, then ``poll(now)`` what has arrived."""

    def __init__(self, config: LinkConfig | None = None) -> None:
        self.config = config or LinkConfig()
        if self.config.baud <= 0:
            raise LinkError(f"baud is {self.config.baud}, it must be > 0")
        self.stats = LinkStats()
        self._rng = np.random.default_rng(self.config.seed)
        self._line_free = -np.inf
        self._heap: list[tuple[float, int, bytes]] = []
        self._count = 0

    def bits(self, data: bytes) -> int:
        extra = UDP_IPV4_HEADER_BYTES if self.config.count_headers else 0
        return 8 * (len(data) + extra)

    def offer(self, data: bytes, now: float) -> None:
        """A datagram reaches the line's input at ``now``."""
        c, s = self.config, self.stats
        s.offered += 1
        start = max(now, self._line_free)
        wait = start - now
        if wait > c.max_queue_s:
            s.queue_dropped += 1
            return
        bits = self.bits(data)
        self._line_free = start + bits / c.baud
        s.line_bits += bits
        s.max_queue_s = max(s.max_queue_s, wait)
        s.queue_delays_s.append(wait)
        if len(s.queue_delays_s) > 100_000:
            del s.queue_delays_s[:50_000]
        loss, jitter, reorder, duplicate = self._rng.random(4)
        if loss < c.loss:
            s.lost += 1
            return
        arrive = self._line_free + c.latency_s + jitter * c.jitter_s
        if reorder < c.reorder:
            arrive += c.reorder_s
            s.reordered += 1
        self._schedule(arrive, data)
        if duplicate < c.duplicate:
            s.duplicated += 1
            self._schedule(arrive + c.duplicate_s, data)

    def _schedule(self, at: float, data: bytes) -> None:
        self._count += 1
        heapq.heappush(self._heap, (at, self._count, data))

    def next_deadline(self) -> float | None:
        """When the next datagram comes out, or None."""
        return self._heap[0][0] if self._heap else None

    def poll(self, now: float) -> list[bytes]:
        """Every datagram that has come out of the line by ``now``, in order."""
        out: list[bytes] = []
        while self._heap and self._heap[0][0] <= now:
            out.append(heapq.heappop(self._heap)[2])
        self.stats.delivered += len(out)
        return out

    def queue_s(self, now: float) -> float:
        """How long a datagram offered at ``now`` would wait for the line."""
        return max(0.0, self._line_free - now)


class LinkRelay:
    """A real UDP relay: datagrams to ``address`` go through a ``LinkModel`` to ``target``.

    Binds its input on ``listen`` (default 127.0.0.1, port 0 = any) and sends from a
    second socket; runs in a daemon thread between ``start()`` and ``close()``.
    """

    def __init__(
        self,
        target: tuple[str, int],
        config: LinkConfig | None = None,
        listen: tuple[str, int] = ("127.0.0.1", 0),
    ) -> None:
        self.model = LinkModel(config)
        self.target = target
        self._in = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._in.bind(listen)
        self._in.setblocking(False)
        enable_timestamps(self._in)
        self._out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._out.bind((listen[0], 0))
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="linkemu", daemon=True)

    @property
    def address(self) -> tuple[str, int]:
        """Where the sender should send."""
        host, port = self._in.getsockname()[:2]
        return str(host), int(port)

    @property
    def source_address(self) -> tuple[str, int]:
        """Where the receiver sees datagrams come from."""
        host, port = self._out.getsockname()[:2]
        return str(host), int(port)

    def start(self) -> LinkRelay:
        self._thread.start()
        return self

    def configure(self, config: LinkConfig) -> None:
        """Change the impairments from now on (the line's queue and randomness carry on)."""
        with self._lock:
            if config.baud <= 0:
                raise LinkError(f"baud is {config.baud}, it must be > 0")
            self.model.config = config

    def stats(self) -> LinkStats:
        with self._lock:
            return self.model.stats

    def _loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                deadline = self.model.next_deadline()
            timeout = 0.05 if deadline is None else min(0.05, max(0.0, deadline - time.monotonic()))
            readable, _, _ = select.select([self._in], [], [], timeout)
            with self._lock:
                if readable:
                    self._drain()
                due = self.model.poll(time.monotonic())
            for data in due:
                try:
                    self._out.sendto(data, self.target)
                except OSError as error:  # receiver gone: keep relaying
                    logger.debug("linkemu: send failed: %s", error)

    def _drain(self) -> None:
        for _ in range(256):
            try:
                data, arrived = receive_stamped(self._in)
            except OSError:  # BlockingIOError: drained
                return
            self.model.offer(data, arrived)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        self._in.close()
        self._out.close()

    def __enter__(self) -> LinkRelay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
