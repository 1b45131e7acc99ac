"""A sender and a receiver session joined by an in-memory link with fault knobs.

Like h11's ConnectionPair: tests say "send these frames, apply this fault, expect these
events". Time is simulated: frame i is captured and sent at ``start + i / fps``, and a
datagram arrives ``latency`` (+ its extra delay) seconds after it was sent.
"""

from __future__ import annotations

import random
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from inkface.protocol import (
    NEUTRAL,
    Event,
    FrameReceived,
    FramesLost,
    ReceiverSession,
    ReceiverSessionConfig,
    SenderSession,
    SenderSessionConfig,
    quantise,
)

Codes = tuple[int, ...]
Frame = tuple[Codes, bool]

NEUTRAL_CODES: Codes = tuple(int(c) for c in quantise(NEUTRAL))


@dataclass
class Faults:
    """What the link does to datagram i (i counts datagrams in the order they were sent)."""

    drop: Collection[int] = ()
    duplicate: Collection[int] = ()
    delay: Mapping[int, float] = field(default_factory=dict)
    loss_rate: float = 0.0
    duplicate_rate: float = 0.0
    reorder_rate: float = 0.0
    """Probability that a datagram is held back by ``reorder_delay`` seconds."""
    reorder_delay: float = 0.05
    seed: int = 0


@dataclass
class Sent:
    index: int
    data: bytes
    sent_at: float
    first_clock: int  # the sender's (unwrapped) clock of its first frame
    count: int


class SessionPair:
    def __init__(
        self,
        sender: SenderSessionConfig | None = None,
        receiver: ReceiverSessionConfig | None = None,
        *,
        latency: float = 0.005,
    ) -> None:
        self.sender = SenderSession(sender or SenderSessionConfig(stream_id=1))
        self.receiver = ReceiverSession(receiver)
        self.latency = latency
        self.sent: list[Sent] = []
        self.frames_pushed: list[Frame] = []  # what the receiver must show, by frame index
        self.events: list[Event] = []
        self._frame_index = 0

    @property
    def fps(self) -> float:
        return self.sender.config.fps

    def push(
        self, frames: Iterable[Frame], start: float = 0.0, *, flush: bool = True
    ) -> list[Sent]:
        """Push frames through the sender; returns the datagrams they produced."""
        out: list[Sent] = []
        batch_first = self._frame_index
        for codes, tracked in frames:
            now = start + self._frame_index / self.fps
            shown = (
                codes
                if tracked
                else (self.frames_pushed[-1][0] if self.frames_pushed else NEUTRAL_CODES)
            )
            self.frames_pushed.append((shown, tracked))
            self._frame_index += 1
            for data in self.sender.push(np.array(codes), tracked, now):
                out.append(self._record(data, now, batch_first))
                batch_first = self._frame_index
        if flush:
            for data in self.sender.flush():
                out.append(
                    self._record(data, start + (self._frame_index - 1) / self.fps, batch_first)
                )
                batch_first = self._frame_index
        return out

    def _record(self, data: bytes, now: float, first: int) -> Sent:
        sent = Sent(len(self.sent), data, now, first, self._frame_index - first)
        self.sent.append(sent)
        return sent

    def deliver(self, sent: Sequence[Sent], faults: Faults | None = None) -> list[Event]:
        """Put datagrams through the faulty link into the receiver; the events, in order."""
        faults = faults or Faults()
        rng = random.Random(faults.seed)
        arrivals: list[tuple[float, int, bytes]] = []
        for order, item in enumerate(sent):
            if item.index in faults.drop or rng.random() < faults.loss_rate:
                continue
            at = item.sent_at + self.latency + faults.delay.get(item.index, 0.0)
            if rng.random() < faults.reorder_rate:
                at += faults.reorder_delay
            arrivals.append((at, 2 * order, item.data))
            if item.index in faults.duplicate or rng.random() < faults.duplicate_rate:
                arrivals.append((at + 0.001, 2 * order + 1, item.data))
        events: list[Event] = []
        for at, _, data in sorted(arrivals):
            events += self.receiver.receive_datagram(data, at)
        if arrivals:  # the reordering window of what still waits passes
            events += self.receiver.poll(max(at for at, _, _ in arrivals) + 1.0)
        self.events += events
        return events

    def run(
        self, frames: Iterable[Frame], faults: Faults | None = None, start: float = 0.0
    ) -> list[Event]:
        return self.deliver(self.push(frames, start), faults)


def frames_received(events: Iterable[Event]) -> list[FrameReceived]:
    return [e for e in events if isinstance(e, FrameReceived)]


def lost_count(events: Iterable[Event]) -> int:
    return sum(e.count for e in events if isinstance(e, FramesLost))


def walk(count: int, seed: int = 0, *, untracked_rate: float = 0.0, step: int = 3) -> list[Frame]:
    """A random walk of codes from neutral (a face that moves), some frames untracked."""
    rng = random.Random(seed)
    codes = list(NEUTRAL_CODES)
    frames: list[Frame] = []
    for _ in range(count):
        codes = [min(255, max(0, c + rng.randint(-step, step))) for c in codes]
        frames.append((tuple(codes), rng.random() >= untracked_rate))
    return frames
