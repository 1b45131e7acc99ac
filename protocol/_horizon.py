"""How far a stream can plausibly have got: the frame-clock horizon and the latency anchor
(docs/protocol.md 4.2, "Plausibility", and 4.4).

This file knows the rate a sender can send at and how a sender's timestamps move; it
knows nothing about datagram bytes or sessions. Time (seconds) is passed in.
"""

from __future__ import annotations

import math
from collections import deque

from ._datagram import TIMESTAMP_MODULUS

__all__ = [
    "EARLY_TOLERANCE",
    "JITTER_S",
    "RATE_MARGIN",
    "TIMESTAMP_SLACK_MS",
    "Anchor",
    "Horizon",
    "Timeline",
]

RATE_MARGIN = 1.25
"""A sender's frame clock is taken to run at most this much faster than its nominal
rate, between datagrams, measured on the receiver's clock (jitter, clock drift)."""
JITTER_S = 0.25
"""Arrival jitter allowed for on top of that: datagrams that came this much early."""
EARLY_TOLERANCE = 0.1
"""How early (in datagram periods) a datagram may come before its earliest plausible
arrival (``Timeline``) and still count as in time: the sender's own timing noise."""
TIMESTAMP_SLACK_MS = 500.0
"""A key datagram whose timestamp is more than this ahead of the stream's earliest
(``Anchor``) does not re-anchor the latency estimate, unless the next key agrees with it."""


def signed_ms(value: float) -> float:
    """``value`` mod 2**16 in [-2**15, 2**15)."""
    diff = value % TIMESTAMP_MODULUS
    return diff - TIMESTAMP_MODULUS if diff >= TIMESTAMP_MODULUS / 2 else diff


class Horizon:
    """The highest frame clock the sender can plausibly have reached by ``now``.

    After every decoded datagram it is at most the next expected clock plus a slack
    (``tighten``); between datagrams it grows at ``RATE_MARGIN`` times the frame rate.
    It is never raised by a datagram, only by time: so a datagram that would skip frames
    (a gap given up, a key datagram ahead) can skip at most what the sender could have
    sent since, however many forged datagrams try, and ``lost`` stays bounded by the time
    that passed.
    """

    def __init__(self) -> None:
        self._clock = 0.0
        self._at = 0.0
        self._rate = 1.0

    def start(self, clock: int, slack: int, fps: float, now: float) -> None:
        """A new stream: its first datagram was decoded at ``now`` and ends before ``clock``."""
        self._rate = fps * RATE_MARGIN
        self._clock, self._at = float(clock + slack), now

    def at(self, now: float) -> float:
        return self._clock + max(0.0, now - self._at) * self._rate

    def tighten(self, clock: int, slack: int, now: float) -> None:
        """A datagram was decoded at ``now``; the next expected frame is ``clock``."""
        self._clock, self._at = min(self.at(now), float(clock + slack)), max(now, self._at)

    def allows(self, clock: int, now: float) -> bool:
        """Whether a datagram whose first frame is at ``clock`` can have been sent by now."""
        return clock <= self.at(now)


class Timeline:
    """When each frame of the stream can arrive at the earliest: ``clock / fps`` plus the
    smallest offset (arrival - clock / fps) of the last ``window`` datagrams that came in
    time. A datagram that arrives earlier than that, by more than ``EARLY_TOLERANCE`` of
    a datagram's period, came before the sender could have sent it (a replay, a
    forgery): it is *early*. A real sender's datagrams are never early, reordered or not,
    unless it sends faster than its rate (``inkface play --speed 0``)."""

    def __init__(self, window: int = 64) -> None:
        self._offsets: deque[float] = deque(maxlen=window)

    def clear(self) -> None:
        self._offsets.clear()

    def due(self, clock: int, fps: float, per_datagram: int) -> float:
        """The earliest plausible arrival (s) of a datagram whose first frame is ``clock``."""
        if not self._offsets:
            return -math.inf
        return clock / fps + min(self._offsets) - EARLY_TOLERANCE * per_datagram / fps

    def note(self, clock: int, arrived: float, fps: float) -> None:
        self._offsets.append(arrived - clock / fps)


def slack_frames(fps: float, per_datagram: int) -> int:
    """The horizon's slack: two datagrams, or ``JITTER_S`` of frames if that is more."""
    return max(2 * per_datagram, math.ceil(fps * JITTER_S))


class Anchor:
    """The latency estimate's anchor: (clock, timestamp_ms) of a key datagram (4.4).

    ``now - timestamp`` of a key is the stream's offset: the one-way delay plus the
    difference of the two clocks, never less than its smallest value so far except by
    jitter. A key whose offset is more than ``TIMESTAMP_SLACK_MS`` below that floor (a
    timestamp from the future) does not re-anchor the estimate, unless the next key
    agrees with it (the sender's clock was stepped): one forged or corrupted timestamp
    can't make the latency negative. A sender that stalled (its timestamps went on, its
    frame clock did not) re-anchors at once.
    """

    def __init__(self) -> None:
        self.clock = 0
        self.timestamp_ms = 0
        self._floor = math.inf
        self._pending: float | None = None  # a refused key's offset
        self.refused = 0

    def reset(self, clock: int, timestamp_ms: int, now: float) -> None:
        """A new stream's first key: anchor on it, whatever its timestamp."""
        self.clock, self.timestamp_ms, self._pending = clock, timestamp_ms, None
        self._floor = signed_ms(now * 1000.0 - timestamp_ms)

    def latency_ms(self, clock: int, fps: float, now: float) -> float:
        sent = self.timestamp_ms + (clock - self.clock) * 1000.0 / fps
        return signed_ms(now * 1000.0 - sent)

    def offer(self, clock: int, timestamp_ms: int, now: float) -> bool:
        """A key datagram of the current stream; whether it re-anchored the estimate."""
        offset = signed_ms(now * 1000.0 - timestamp_ms)
        agrees = self._pending is not None and abs(offset - self._pending) <= TIMESTAMP_SLACK_MS
        if offset >= self._floor - TIMESTAMP_SLACK_MS or agrees:
            self.clock, self.timestamp_ms, self._pending = clock, timestamp_ms, None
            self._floor = offset if agrees else min(self._floor, offset)
            return True
        self._pending = offset
        self.refused += 1
        return False
