"""Receiver session: datagrams -> events (loss, reordering, duplicates, restarts).

This file knows the receiver's decoding position and what each arriving datagram does to
it; it knows nothing about sockets or clocks: the arrival time ``now`` (seconds) is
passed in. docs/protocol.md section 4.2.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

from ._datagram import (
    ALL_FRESH,
    AUTH_TAG_BYTES,
    CLOCK_MODULUS,
    KIND_PARAMETERS,
    SEQ_MODULUS,
    RawDatagram,
    StreamInfo,
    apply_frames,
    decode_datagram,
    split_datagram,
)
from ._errors import ProtocolError
from ._events import (
    DatagramImplausible,
    DatagramMalformed,
    DuplicateDropped,
    Event,
    FrameReceived,
    FramesLost,
    LateDropped,
    StreamRestarted,
    StreamStarted,
)
from ._horizon import (
    Anchor,
    Horizon,
    Timeline,
    slack_frames,
)
from ._params import PARAM_COUNT
from ._repair import Repair, Resolved, Unit

__all__ = [
    "BodyDecoder",
    "ReceiverSessionConfig",
    "ReceiverCounters",
    "ReceiverSession",
    "Verifier",
]

Codes = tuple[int, ...]
Verifier = Callable[[bytes, bytes], bool]
"""Given (datagram up to the tag, tag): whether the tag is right."""
BodyDecoder = Callable[[RawDatagram], Sequence[tuple[Codes, bool]]]
"""Decodes the body of another payload kind into absolute (codes, tracked) frames."""

_QUARTER_SEQ = SEQ_MODULUS // 4
WARY_S = 10.0
"""After an implausible datagram, how long an early datagram in sequence waits for the
real one too (otherwise only datagrams that would skip others wait)."""


def _signed(value: int, modulus: int) -> int:
    """``value`` mod ``modulus`` in [-modulus/2, modulus/2)."""
    half = modulus // 2
    return (value + half) % modulus - half


@dataclass(frozen=True, slots=True)
class ReceiverSessionConfig:
    """How patient a ReceiverSession is."""

    max_pending: int = 32
    """Datagrams held while waiting for a missing earlier one (reordering). When more
    wait, the gap is given up at once."""
    reorder_s: float = 0.0
    """How long a datagram that came after a gap waits for the missing one before the gap
    is given up: its frames are counted lost and decoding goes on, approximately until the
    refresh slots have renewed every parameter (docs/protocol.md 4.2). Default 0: decode at
    once; a missing datagram that comes later still repairs the codes (``repaired``)."""
    reorder_frames: int = 256
    """A key datagram of the current stream at most this many frames behind the decoded
    position is a late datagram; further behind, it is taken as a restarted sender."""


@dataclass(frozen=True, slots=True)
class ReceiverCounters:
    datagrams: int = 0
    """Every datagram given to receive_datagram."""
    frames_decoded: int = 0
    approximate: int = 0
    """Of the decoded: frames after a loss whose codes are not all exact yet (section 4.3)."""
    malformed: int = 0
    """Datagrams that broke the format or failed authentication (included in datagrams)."""
    unauthenticated: int = 0
    """Of the malformed: missing or wrong auth tag (only with a verifier)."""
    lost: int = 0
    """Frames that will never be decoded (gaps, undecodable deltas)."""
    duplicates: int = 0
    late: int = 0
    repaired: int = 0
    """Datagrams that came after their gap was given up and made the codes exact again."""
    restarts: int = 0
    implausible: int = 0
    """Well-formed datagrams refused because the stream can't have sent them by then (a
    jump past the horizon, more frames than its key datagrams, a key clock far behind):
    forged, replayed or corrupted (docs/protocol.md 4.2, "Plausibility")."""


class ReceiverSession:
    """Datagrams in (with the time they arrived), events out, in frame-clock order.

    Never raises for bad input: a malformed datagram becomes a DatagramMalformed event
    and a count. ``body_decoders`` adds payload kinds (e.g. FAP frames, kind 1);
    ``verifier`` makes an auth tag mandatory (docs/protocol.md, "Authentication").
    Call ``poll(now)`` when no datagram came for a while (e.g. once per rendered frame):
    it gives up a gap whose reordering window has passed and decodes what waited.
    """

    def __init__(
        self,
        config: ReceiverSessionConfig | None = None,
        *,
        body_decoders: Mapping[int, BodyDecoder] | None = None,
        verifier: Verifier | None = None,
    ) -> None:
        self.config = config if config is not None else ReceiverSessionConfig()
        self._decoders = dict(body_decoders or {})
        self._verifier = verifier
        self._counts: dict[str, int] = asdict(ReceiverCounters())
        self.stream_id: int | None = None
        self.fps: float | None = None
        self._next_clock = 0
        self._next_ext = 0
        self._reference: Codes | None = None
        self._fresh = 0  # bit i: parameter i is exact (ALL_FRESH when in step with the sender)
        self._per_datagram = 1  # frames in the stream's key datagrams (gap -> lost frames)
        self._outage = False  # nothing decoded for a quarter cycle: seq may be ambiguous
        self._anchor = Anchor()  # the latency estimate's key datagram (4.4)
        self._horizon = Horizon()  # the highest clock the sender can have reached
        self._timeline = Timeline()  # when each frame can arrive at the earliest
        self._wary_until = -math.inf  # implausible datagrams were seen: early ones wait
        self._last_progress = 0.0
        self._pending: dict[int, Unit] = {}
        self._repair = Repair()
        self._early: list[Unit] = []  # before the first key datagram: order of arrival
        self._decoded: deque[int] = deque(maxlen=SEQ_MODULUS)
        self._key_clocks: deque[int] = deque(maxlen=16)

    @property
    def counters(self) -> ReceiverCounters:
        return ReceiverCounters(**self._counts)

    @property
    def synchronised(self) -> bool:
        """Whether every parameter is exact: the last decoded frame is the sender's."""
        return self.stream_id is not None and self._fresh == ALL_FRESH

    def receive_datagram(self, data: bytes, now: float) -> list[Event]:
        """Apply one datagram that arrived at ``now`` (seconds); the events it caused."""
        self._counts["datagrams"] += 1
        try:
            unit = self._parse(bytes(data))
        except ProtocolError as error:
            self._counts["malformed"] += 1
            return [DatagramMalformed(str(error))]
        unit.arrived = now
        events: list[Event] = []
        self._check_idle(now)
        if unit.stream is not None:
            self._on_key(unit, now, events)
        else:
            self._on_delta(unit, now, events)
        self._expire(now, events)
        return events

    def poll(self, now: float) -> list[Event]:
        """Give up a gap whose reordering window (``reorder_s``) has passed at ``now``."""
        events: list[Event] = []
        self._check_idle(now)
        self._expire(now, events)
        return events

    # -- parsing

    def _parse(self, data: bytes) -> Unit:
        raw = split_datagram(data)
        if self._verifier is not None:
            self._authenticate(data, raw)
        if raw.header.kind == KIND_PARAMETERS:
            datagram = decode_datagram(data)

            def resolve(reference: Codes | None) -> Resolved:
                return apply_frames(datagram, reference)

            return Unit(datagram.seq, len(datagram.frames), datagram.stream, resolve)
        decoder = self._decoders.get(raw.header.kind)
        if decoder is None:
            raise ProtocolError(
                f"field kind is {raw.header.kind}, this receiver has no decoder for it"
            )
        frames = [
            (tuple(int(c) for c in codes), bool(tracked), ALL_FRESH)
            for codes, tracked in decoder(raw)
        ]
        if len(frames) != raw.header.count:
            raise ProtocolError(
                f"body holds {len(frames)} frames, field count is {raw.header.count}"
            )
        for codes, _, _ in frames:
            if len(codes) != PARAM_COUNT or not all(0 <= c <= 255 for c in codes):
                raise ProtocolError(f"body decoder gave codes {codes}, expected ten in 0..255")
        return Unit(raw.header.seq, raw.header.count, raw.stream, lambda _reference: frames)

    def _authenticate(self, data: bytes, raw: RawDatagram) -> None:
        assert self._verifier is not None
        if raw.auth_tag is None:
            self._counts["unauthenticated"] += 1
            raise ProtocolError("field auth is 0, this receiver requires an auth tag")
        if not self._verifier(data[:-AUTH_TAG_BYTES], raw.auth_tag):
            self._counts["unauthenticated"] += 1
            raise ProtocolError(
                f"field auth_tag is {raw.auth_tag.hex()}, it does not match the key"
            )

    # -- key datagrams

    def _on_key(self, unit: Unit, now: float, events: list[Event]) -> None:
        stream = unit.stream
        assert stream is not None
        if self.stream_id is None:
            events.append(StreamStarted(stream.stream_id, stream.fps, stream.clock))
            self._resync(unit, stream.clock, now, events, fresh=True)
            return
        if stream.stream_id != self.stream_id:
            self._restart(unit, now, events)
            return
        self._vouch(self._ext(unit.seq), now, events)
        diff = _signed(stream.clock - self._next_clock, CLOCK_MODULUS)
        if diff < 0 and not self._outage and self._ext(unit.seq) in self._repair.holes:
            self._repair_with(unit, self._ext(unit.seq), events)
            return
        if diff < 0:
            if stream.clock in self._key_clocks:
                self._drop(DuplicateDropped(unit.seq), "duplicates", events)
            elif -diff <= self.config.reorder_frames:
                self._drop(LateDropped(unit.seq), "late", events)
            elif self._outage:  # a restarted sender that drew the same stream id
                self._restart(unit, now, events)
            else:
                self._implausible(unit, f"key clock is {-diff} frames behind", events)
            return
        if diff > 0 and not self._horizon.allows(self._next_clock + diff, now):
            if self._outage:
                self._restart(unit, now, events)
            else:
                self._implausible(unit, f"key clock is {diff} frames ahead", events)
            return
        if diff > 0 and now < self._due(self._next_clock + diff):
            self._implausible(unit, f"key clock is {diff} frames ahead, it came early", events)
            return
        if diff == 0 and not self._outage and self._ext(unit.seq) == self._next_ext:
            self._note_key(stream, self._next_clock, now)
            self._apply(unit, self._next_ext, now, events)
            self._drain(now, events)
            return
        self._lose(diff, events)
        self._resync(unit, self._next_clock + diff, now, events, fresh=False)

    def _restart(self, unit: Unit, now: float, events: list[Event]) -> None:
        stream = unit.stream
        assert stream is not None and self.stream_id is not None
        self._counts["restarts"] += 1
        events.append(StreamRestarted(stream.stream_id, stream.fps, stream.clock, self.stream_id))
        self._early += list(self._pending.values())  # re-sorted against the new key
        self._pending.clear()
        self._resync(unit, stream.clock, now, events, fresh=True)

    def _resync(
        self, unit: Unit, clock: int, now: float, events: list[Event], *, fresh: bool
    ) -> None:
        """Decode from key datagram ``unit`` on, its first frame at extended ``clock``.

        Waiting datagrams after it (by sequence number) stay pending; those before it are
        dropped: for a ``fresh`` (new) stream they are counted lost here, otherwise they
        lie in the gap that the caller already counted from the frame clocks.
        """
        stream = unit.stream
        assert stream is not None
        waiting = self._early + list(self._pending.values())
        self._early, self._pending = [], {}
        self.stream_id, self.fps = stream.stream_id, stream.fps
        ext = self._next_ext + (unit.seq - self._next_ext) % SEQ_MODULUS
        orphans = 0
        for other in waiting:
            offset = _signed(other.seq - unit.seq, SEQ_MODULUS)
            if offset > 0 and other.count > unit.count:
                self._implausible(other, f"{other.count} frames, the key has {unit.count}", events)
            elif offset > 0:
                self._pending[ext + offset] = other
            elif fresh:
                orphans += other.count
        if orphans:
            self._counts["lost"] += orphans
            events.append(FramesLost(None, orphans))
        self._next_clock = clock
        self._reference = None
        self._outage = False
        self._repair.clear()
        self._decoded.clear()
        if fresh:
            self._anchor.reset(clock, stream.timestamp_ms, now)
            self._key_clocks.append(stream.clock)
            self._timeline.clear()
        else:
            self._note_key(stream, clock, now)
        self._apply(unit, ext, now, events)
        if fresh:  # a new stream: its own horizon, from its first datagram
            self._horizon.start(self._next_clock, self._slack(), stream.fps, now)
        self._drain(now, events)

    def _note_key(self, stream: StreamInfo, clock: int, now: float) -> None:
        self._anchor.offer(clock, stream.timestamp_ms, now)
        self._key_clocks.append(stream.clock)

    # -- delta datagrams

    def _on_delta(self, unit: Unit, now: float, events: list[Event]) -> None:
        if self.stream_id is None:
            self._early.append(unit)
            if len(self._early) > self.config.max_pending:
                dropped = self._early.pop(0)
                self._counts["lost"] += dropped.count
                events.append(FramesLost(None, dropped.count))
            return
        if self._outage:
            self._after_outage(unit, now, events)
            return
        if unit.count > self._per_datagram:
            reason = f"{unit.count} frames, the stream's key datagrams have {self._per_datagram}"
            self._implausible(unit, reason, events)
            return
        ext = self._ext(unit.seq)
        if ext in self._repair.holes:
            self._repair_with(unit, ext, events)
        elif ext < self._next_ext:
            if ext in self._decoded:
                self._drop(DuplicateDropped(unit.seq), "duplicates", events)
            else:
                self._drop(LateDropped(unit.seq), "late", events)
        elif ext in self._pending and not self._gives_way(self._pending[ext], ext, now, events):
            self._drop(DuplicateDropped(unit.seq), "duplicates", events)
        elif not self._contiguous(ext) and not self._horizon.allows(self._clock_of(ext), now):
            ahead = ext - self._next_ext
            self._implausible(unit, f"seq is {ahead} datagrams ahead", events)
        else:
            self._vouch(ext, now, events)
            unit.due = self._hold_until(ext, now)
            if ext == self._next_ext and now >= unit.due:
                self._apply(unit, ext, now, events)
                self._drain(now, events)
                return
            self._pending[ext] = unit
            if len(self._pending) > self.config.max_pending:
                self._overflow(now, events)

    def _vouch(self, ext: int, now: float, events: list[Event]) -> None:
        """The early datagram that waits in sequence is followed by its successor ``ext``:
        a sender that sends faster than its rate (or shifted its timing), not a replay
        (whose real one would have come): decode it now."""
        if ext == self._next_ext + 1 and self._next_ext in self._pending:
            self._apply(self._pending.pop(self._next_ext), self._next_ext, now, events)

    def _contiguous(self, ext: int) -> bool:
        """Whether ``ext`` is the next datagram, or the one after an early one that waits:
        in sequence, so it skips nothing and the horizon does not apply."""
        return ext == self._next_ext or (ext == self._next_ext + 1 and ext - 1 in self._pending)

    def _hold_until(self, ext: int, now: float) -> float:
        """An early datagram waits until its earliest plausible arrival, but never longer
        than the sender takes to send it after the last decoded one: the real datagram
        with its number comes by then and takes its place (``_gives_way``)."""
        due = self._due(self._clock_of(ext))
        if due <= now or (ext == self._next_ext and now >= self._wary_until):
            return -math.inf
        period = self._per_datagram / (self.fps or 1.0)  # the real one: due + period / 2
        return min(due + period, now + (ext - self._next_ext + 1.5) * period)

    def _gives_way(self, waiting: Unit, ext: int, now: float, events: list[Event]) -> bool:
        """A second datagram with the sequence number of one that waits: the waiting one
        gives way if it came early and this one did not (it was a replay or a forgery)."""
        if waiting.due <= waiting.arrived or now < self._due(self._clock_of(ext)):
            return False
        del self._pending[ext]
        self._implausible(waiting, "another datagram with its seq came at its time", events)
        return True

    def _overflow(self, now: float, events: list[Event]) -> None:
        """More than max_pending wait: the farthest early one goes, else the gap is given up."""
        early = [ext for ext, unit in self._pending.items() if now < unit.due]
        if early:
            self._implausible(self._pending.pop(max(early)), "came early", events)
        else:
            self._give_up_gap(now, events)

    def _after_outage(self, unit: Unit, now: float, events: list[Event]) -> None:
        """A delta datagram after a long silence: its sequence number may be a whole cycle
        off. It is placed (and decoded like any other) only when the time that passed at
        the stream's rate agrees; else it waits, like every delta datagram until then, for
        a key datagram, whose clock counts the frames that were lost."""
        fps = self.fps or 1.0
        elapsed = (now - self._last_progress) * fps / self._per_datagram
        expected = round(self._next_ext - 1 + elapsed)
        ext = self._ext(unit.seq)
        if expected + _signed(unit.seq - expected, SEQ_MODULUS) != ext:
            return
        self._outage = False
        self._on_delta(unit, now, events)

    def _give_up_gap(self, now: float, events: list[Event]) -> None:
        """Count the frames of the missing datagrams before the first waiting one as lost
        and decode on from there: approximately, until every parameter is refreshed (or
        the missing datagrams come after all, ``_repair_with``)."""
        first = min(self._pending)
        if self._reference is not None:
            self._repair.open(self._next_ext, first, self._reference, self._fresh)
        missing = (first - self._next_ext) * self._per_datagram
        self._lose(missing, events)
        self._next_clock += missing
        self._fresh = 0
        self._next_ext = first
        self._drain(now, events)

    def _repair_with(self, unit: Unit, ext: int, events: list[Event]) -> None:
        """A datagram of a given-up gap arrived: its frames stay lost, but the codes of the
        frames to come are recomputed as if it had come in time (docs/protocol.md 4.2)."""
        self._counts["repaired"] += 1
        self._decoded.append(ext)
        state = self._repair.fill(ext, unit, self._next_ext)
        if state is not None:
            self._reference, self._fresh = state

    def _expire(self, now: float, events: list[Event]) -> None:
        while self._pending:
            first = min(self._pending)
            if now < self._pending[first].due:  # it came early: it waits
                return
            if first == self._next_ext:  # an early one in sequence whose time came
                self._drain(now, events)
                continue
            oldest = min(unit.arrived for unit in self._pending.values())
            if now - oldest < self.config.reorder_s:
                return
            self._give_up_gap(now, events)

    # -- shared

    def _ext(self, seq: int) -> int:
        return self._next_ext + _signed(seq - self._next_ext, SEQ_MODULUS)

    def _check_idle(self, now: float) -> None:
        """After a quarter of a sequence-number cycle of silence the numbers may be
        ambiguous (a half cycle missed, with margin for the sender's timing)."""
        if (
            self.stream_id is not None
            and self.fps is not None
            and now - self._last_progress > _QUARTER_SEQ * self._per_datagram / self.fps
        ):
            self._outage = True

    def _drain(self, now: float, events: list[Event]) -> None:
        while self._next_ext in self._pending and now >= self._pending[self._next_ext].due:
            self._apply(self._pending.pop(self._next_ext), self._next_ext, now, events)

    def _apply(self, unit: Unit, ext: int, now: float, events: list[Event]) -> None:
        self._timeline.note(self._next_clock, unit.arrived, self.fps or 1.0)
        frames = unit.resolve(self._reference)  # a delta is only applied with a reference
        for codes, tracked, fresh in frames:
            self._fresh |= fresh
            exact = self._fresh == ALL_FRESH
            events.append(
                FrameReceived(self._next_clock, codes, tracked, self._latency_ms(now), exact)
            )
            self._counts["approximate"] += int(not exact)
            self._next_clock += 1
        if frames:
            self._reference = frames[-1][0]
        self._repair.note(ext, unit, self._fresh)
        self._counts["frames_decoded"] += len(frames)
        if unit.stream is not None:  # the stream's frames per datagram (section 4.1)
            self._per_datagram = max(1, unit.count)
        self._decoded.append(ext)
        self._next_ext = ext + 1
        self._last_progress = now
        self._horizon.tighten(self._next_clock, self._slack(), now)

    def _slack(self) -> int:
        return slack_frames(self.fps or 1.0, self._per_datagram)

    def _clock_of(self, ext: int) -> int:
        """The first frame clock of the datagram with extended sequence number ``ext``."""
        return self._next_clock + (ext - self._next_ext) * self._per_datagram

    def _due(self, clock: int) -> float:
        return self._timeline.due(clock, self.fps or 1.0, self._per_datagram)

    def _latency_ms(self, now: float) -> float:
        return self._anchor.latency_ms(self._next_clock, self.fps or 1.0, now)

    def _implausible(self, unit: Unit, reason: str, events: list[Event]) -> None:
        self._counts["implausible"] += 1
        self._wary_until = max(self._wary_until, unit.arrived + WARY_S)
        events.append(DatagramImplausible(unit.seq, reason))

    def _lose(self, count: int, events: list[Event]) -> None:
        if count > 0:
            self._counts["lost"] += count
            events.append(FramesLost(self._next_clock, count))

    def _drop(self, event: Event, counter: str, events: list[Event]) -> None:
        self._counts[counter] += 1
        events.append(event)
