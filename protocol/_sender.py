"""Sender session: frames -> datagrams (sequence numbers, frame clock, key datagrams).

This file knows how a stream is cut into datagrams, when a key datagram is due and how
a datagram is signed, for both payload kinds (parameter frames, FAP frames; their bit
layouts are _datagram.py's and _fap_packet.py's); it knows nothing about sockets or
clocks: the capture time ``now`` (seconds) is passed in. docs/protocol.md section 4.1.
"""

from __future__ import annotations

import math
import secrets
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ._datagram import (
    AUTH_TAG_BYTES,
    CLOCK_MODULUS,
    KIND_FAP,
    KIND_PARAMETERS,
    MAX_FRAMES_PER_DATAGRAM,
    SEQ_MODULUS,
    TIMESTAMP_MODULUS,
    Datagram,
    StreamInfo,
    encode_datagram,
    frame_records,
)
from ._errors import ProtocolError
from ._fap_packet import FapDatagram, FapFrame, check_fap_frame, encode_fap_datagram
from ._params import NEUTRAL, PARAM_COUNT, quantise

__all__ = ["Authenticator", "SenderSessionConfig", "SenderCounters", "SenderSession"]

Codes = tuple[int, ...]
Authenticator = Callable[[bytes], bytes]
"""Given a datagram up to (not including) its tag, with the auth flag set: the 4-byte tag."""

_NEUTRAL_CODES: Codes = tuple(int(c) for c in quantise(NEUTRAL))
_PUSH = {KIND_PARAMETERS: ("push", "parameter frames"), KIND_FAP: ("push_fap", "FAP frames")}
"""Payload kind -> (the method that adds its frames, what it carries)."""


@dataclass(frozen=True, slots=True)
class SenderSessionConfig:
    """How a SenderSession frames its stream."""

    fps: float = 30.0
    """Nominal frames per second of the stream; sent in hundredths (0.01 .. 655.35)."""
    frames_per_datagram: int = 1
    """Frames packed into one datagram, 1..8. More saves header bits and adds latency."""
    key_interval: int = 30
    """A datagram whose first frame is this many frames (or more) after the last key
    datagram's first frame is a key datagram. Bounds the damage of a loss (docs, 4.3)."""
    startup_keys: int = 2
    """The first datagrams after a start or restart that are all key datagrams."""
    stream_id: int | None = None
    """0..255; None: a random one. A receiver sees a new stream id as a restart."""
    first_clock: int = 0
    """Frame clock of the first frame, 0 .. 2**24-1."""
    first_seq: int = 0
    """Sequence number of the first datagram, 0..127."""
    kind: int = KIND_PARAMETERS
    """Payload kind of every datagram: KIND_PARAMETERS (0, our ten codes as key/delta
    frames, added by ``push``) or KIND_FAP (1, FAP frames that each stand alone, added by
    ``push_fap``). The sequencing, keys and signing are the same for both."""

    def __post_init__(self) -> None:
        fps_centi = round(self.fps * 100)
        if not 1 <= fps_centi <= 0xFFFF:
            raise ProtocolError(f"fps is {self.fps}, it must be 0.01..655.35")
        if not 1 <= self.frames_per_datagram <= MAX_FRAMES_PER_DATAGRAM:
            raise ProtocolError(
                f"frames_per_datagram is {self.frames_per_datagram}, "
                f"it must be 1..{MAX_FRAMES_PER_DATAGRAM}"
            )
        if self.key_interval < 1:
            raise ProtocolError(f"key_interval is {self.key_interval}, it must be at least 1")
        if self.startup_keys < 1:
            raise ProtocolError(f"startup_keys is {self.startup_keys}, it must be at least 1")
        if self.stream_id is not None and not 0 <= self.stream_id <= 255:
            raise ProtocolError(f"stream_id is {self.stream_id}, it must be 0..255")
        if not 0 <= self.first_clock < CLOCK_MODULUS:
            raise ProtocolError(
                f"first_clock is {self.first_clock}, it must be 0..{CLOCK_MODULUS - 1}"
            )
        if not 0 <= self.first_seq < SEQ_MODULUS:
            raise ProtocolError(f"first_seq is {self.first_seq}, it must be 0..{SEQ_MODULUS - 1}")
        if self.kind not in _PUSH:
            raise ProtocolError(
                f"kind is {self.kind}, it must be {KIND_PARAMETERS} (parameter frames) "
                f"or {KIND_FAP} (FAP frames)"
            )


@dataclass(frozen=True, slots=True)
class SenderCounters:
    datagrams: int = 0
    key_datagrams: int = 0
    frames: int = 0
    payload_bytes: int = 0


class SenderSession:
    """Turns frames, with their capture times, into datagrams of one payload kind.

    Parameter frames (``config.kind`` KIND_PARAMETERS): ``push`` ten codes and a tracked
    flag; an untracked frame's codes are ignored: it repeats the previous codes (neutral
    at the start), which is what the receiver shows and records. FAP frames (KIND_FAP):
    ``push_fap`` a FapFrame, or None where there was no face. Either returns the
    datagrams that became complete (0 or 1); ``flush`` sends a partial one.
    """

    def __init__(
        self,
        config: SenderSessionConfig | None = None,
        *,
        authenticator: Authenticator | None = None,
    ):
        self.config = config if config is not None else SenderSessionConfig()
        self._authenticator = authenticator
        self._fps_centi = round(self.config.fps * 100)
        self._counters = SenderCounters()
        self._clock = self.config.first_clock
        self._seq = self.config.first_seq
        self._start_stream(self.config.stream_id)

    def _start_stream(self, stream_id: int | None) -> None:
        self.stream_id = secrets.randbelow(256) if stream_id is None else stream_id
        self._previous: Codes = _NEUTRAL_CODES
        self._times: list[float] = []  # capture times of the frames not sent yet
        self._codes: list[tuple[Codes, bool]] = []  # their payload: parameter frames
        self._faps: list[FapFrame | None] = []  # or FAP frames
        self._refresh = True
        self._keys_left = self.config.startup_keys
        self._last_key_clock: int | None = None

    @property
    def counters(self) -> SenderCounters:
        return self._counters

    @property
    def clock(self) -> int:
        """Frame clock (mod 2**24) the next pushed frame will get."""
        return (self._clock + len(self._times)) % CLOCK_MODULUS

    @property
    def seq(self) -> int:
        """Sequence number (0..127) the next datagram will get."""
        return self._seq

    @property
    def key_due(self) -> bool:
        """Whether the next datagram flushed will be a key datagram (section 4.1)."""
        return (
            self._keys_left > 0
            or self._last_key_clock is None
            or ((self._clock - self._last_key_clock) % CLOCK_MODULUS >= self.config.key_interval)
        )

    def request_key(self) -> None:
        """Make the next datagram a key datagram (section 4.1: keys may come at any time)."""
        self._keys_left = max(self._keys_left, 1)

    def restart(self, stream_id: int | None = None) -> None:
        """Start a new stream: new id, the next datagrams are keys; unsent frames are dropped."""
        self._clock = (self._clock + len(self._times)) % CLOCK_MODULUS
        self._start_stream(stream_id)

    def push(
        self, codes: npt.ArrayLike, tracked: bool, now: float, *, refresh: bool = True
    ) -> list[bytes]:
        """Add one parameter frame captured at ``now`` (seconds); the datagrams now ready.

        ``refresh=False``: if this frame would carry the datagram's refresh slot and its
        codes are the previous frame's, send it as a 2-bit repeat frame instead (a rate
        controller on a busy line; the rotation goes on with the next datagram).
        """
        self._expect(KIND_PARAMETERS)
        self._refresh = self._refresh and refresh
        if tracked:
            value = _checked_codes(codes)
        else:
            value = self._codes[-1][0] if self._codes else self._previous
        self._codes.append((value, bool(tracked)))
        return self._add(now)

    def push_parameters(
        self, values: npt.ArrayLike | None, tracked: bool, now: float
    ) -> list[bytes]:
        """Like push, with physical values (quantised here); ``values`` unused when untracked."""
        if tracked and values is None:
            raise ProtocolError("a tracked frame needs parameter values")
        codes = (
            quantise(values) if tracked and values is not None else np.zeros(PARAM_COUNT, np.uint8)
        )
        return self.push(codes, tracked, now)

    def push_fap(self, frame: FapFrame | None, now: float) -> list[bytes]:
        """Add one FAP frame captured at ``now`` (seconds), None for no face; the datagrams
        now ready. ProtocolError (nothing added) if ``frame`` cannot be encoded."""
        self._expect(KIND_FAP)
        if frame is not None:
            check_fap_frame(frame)
        self._faps.append(frame)
        return self._add(now)

    def _expect(self, kind: int) -> None:
        if self.config.kind != kind:
            method, what = _PUSH[kind]
            ours, carried = _PUSH[self.config.kind]
            raise ProtocolError(
                f"{method} adds {what}, but this session sends {carried} "
                f"(kind {self.config.kind}): use {ours}"
            )

    def _add(self, now: float) -> list[bytes]:
        self._times.append(float(now))
        if len(self._times) >= self.config.frames_per_datagram:
            return self.flush()
        return []

    def flush(self) -> list[bytes]:
        """Send the frames pushed so far as one datagram (nothing if there are none)."""
        if not self._times:
            return []
        key = self.key_due
        stream = self._stream_info() if key else None
        tag = bytes(AUTH_TAG_BYTES) if self._authenticator is not None else None
        data = self._encode(stream, tag)
        if self._authenticator is not None:
            data = self._sign(data)
        self._account(data, key)
        if stream is not None:
            self._last_key_clock = stream.clock
            self._keys_left = max(0, self._keys_left - 1)
        self._clock = (self._clock + len(self._times)) % CLOCK_MODULUS
        self._seq = (self._seq + 1) % SEQ_MODULUS
        self._refresh = True
        self._previous = self._codes[-1][0] if self._codes else self._previous
        self._times, self._codes, self._faps = [], [], []
        return [data]

    def _stream_info(self) -> StreamInfo:
        return StreamInfo(
            stream_id=self.stream_id,
            fps_centi=self._fps_centi,
            clock=self._clock,
            timestamp_ms=math.floor(self._times[0] * 1000.0) % TIMESTAMP_MODULUS,
        )

    def _encode(self, stream: StreamInfo | None, tag: bytes | None) -> bytes:
        """The datagram of the frames not sent yet, with a zero tag where it is signed."""
        if self.config.kind == KIND_FAP:
            return encode_fap_datagram(FapDatagram(self._seq, tuple(self._faps), stream, tag))
        key = stream is not None
        frames = frame_records(self._previous, self._codes, key, self._seq, self._refresh)
        return encode_datagram(
            Datagram(seq=self._seq, frames=tuple(frames), stream=stream, auth_tag=tag)
        )

    def _sign(self, data: bytes) -> bytes:
        assert self._authenticator is not None
        signed = data[:-AUTH_TAG_BYTES]
        tag = self._authenticator(signed)
        if len(tag) != AUTH_TAG_BYTES:
            raise ProtocolError(
                f"authenticator returned {len(tag)} bytes, the tag is {AUTH_TAG_BYTES}"
            )
        return signed + tag

    def _account(self, data: bytes, key: bool) -> None:
        c = self._counters
        self._counters = SenderCounters(
            datagrams=c.datagrams + 1,
            key_datagrams=c.key_datagrams + int(key),
            frames=c.frames + len(self._times),
            payload_bytes=c.payload_bytes + len(data),
        )


def _checked_codes(codes: npt.ArrayLike) -> Codes:
    """A tracked frame's ten codes as ints; ProtocolError unless (10,) integers 0..255."""
    array = np.asarray(codes)
    if array.shape != (PARAM_COUNT,) or not np.issubdtype(array.dtype, np.integer):
        raise ProtocolError(
            f"codes have shape {array.shape} and dtype {array.dtype}, "
            f"expected ({PARAM_COUNT},) integers"
        )
    if array.min() < 0 or array.max() > 255:
        raise ProtocolError(f"codes range {array.min()}..{array.max()}, they must be 0..255")
    return tuple(int(c) for c in array)
