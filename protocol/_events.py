"""What a ReceiverSession tells its owner: facts about the stream, as frozen dataclasses.

This file knows event names and fields; it knows nothing about how they are detected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ._params import dequantise

__all__ = [
    "DatagramImplausible",
    "DatagramMalformed",
    "DuplicateDropped",
    "Event",
    "FrameReceived",
    "FramesLost",
    "LateDropped",
    "StreamRestarted",
    "StreamStarted",
]


@dataclass(frozen=True, slots=True)
class StreamStarted:
    """The first key datagram of the first stream arrived: frames follow at ``fps``."""

    stream_id: int
    fps: float
    clock: int


@dataclass(frozen=True, slots=True)
class StreamRestarted:
    """A key datagram of a different stream (a restarted sender) replaced the current one."""

    stream_id: int
    fps: float
    clock: int
    previous_stream_id: int


@dataclass(frozen=True, slots=True)
class FrameReceived:
    """One decoded frame, in frame-clock order.

    ``clock`` counts frames at the stream's fps (extended: it does not wrap).
    ``codes`` are the ten quantised parameters (for an untracked frame: the last tracked
    codes, or those of the key frame). ``latency_ms`` is now minus the sender's capture
    time, estimated from the last key datagram's timestamp; it is meaningful only when
    sender and receiver read the same clock (one host). ``exact`` is False for a frame
    decoded after a loss before the refresh slots renewed every parameter: its codes are
    the sender's changes applied to what the receiver had, close but not guaranteed
    (docs/protocol.md 4.3).
    """

    clock: int
    codes: tuple[int, ...]
    tracked: bool
    latency_ms: float
    exact: bool = True

    def parameters(self) -> npt.NDArray[np.float64]:
        """The ten physical values (dequantised codes), shape (10,)."""
        return dequantise(np.array(self.codes, dtype=np.uint8))


@dataclass(frozen=True, slots=True)
class FramesLost:
    """``count`` frames that will never be decoded, starting at ``first_clock``.

    ``first_clock`` is None for frames received before any key datagram (position unknown).
    """

    first_clock: int | None
    count: int


@dataclass(frozen=True, slots=True)
class DuplicateDropped:
    """A datagram that was already received (``seq`` is its 7-bit sequence number)."""

    seq: int


@dataclass(frozen=True, slots=True)
class LateDropped:
    """A datagram that arrived after its frames were given up as lost or passed."""

    seq: int


@dataclass(frozen=True, slots=True)
class DatagramMalformed:
    """A datagram that broke the format (or failed authentication); ``reason`` says how."""

    reason: str


@dataclass(frozen=True, slots=True)
class DatagramImplausible:
    """A well-formed datagram the stream can't have sent by now (docs/protocol.md 4.2,
    "Plausibility"): forged, replayed or corrupted; ``reason`` says how. Nothing changed."""

    seq: int
    reason: str


Event = (
    StreamStarted
    | StreamRestarted
    | FrameReceived
    | FramesLost
    | DuplicateDropped
    | LateDropped
    | DatagramMalformed
    | DatagramImplausible
)
