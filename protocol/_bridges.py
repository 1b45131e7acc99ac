"""Bridges from other trackers' wire formats to our ten parameters (sans-IO).

``_osf`` and ``_vmc`` decode the datagrams (``decode_osf``, ``VmcReceiver``); this file
adds the step that needs the landmark geometry of ``_landmarks``: OpenSeeFace records to
parameters. The daemons (``inkface receive
--input osf|vmc``, ``inkface bridge``) feed datagrams to :class:`OsfInput`,
:class:`VmcInput` or :class:`OursInput`; all three have the same small surface
(``feed(datagram, now) -> list of (10,) physical vectors``, ``counters()``,
``malformed``, ``last_error``) and never raise on bad input. Untracked frames give no
vector: the caller holds the last one or eases to neutral, as for our own stream.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._events import DatagramMalformed, FrameReceived
from ._landmarks import parameters_from_landmarks
from ._osf import OsfRecord, decode_osf
from ._receiver import ReceiverSession
from ._vmc import VmcReceiver

__all__ = ["OsfInput", "OursInput", "VmcInput", "parameters_from_osf"]

FloatArray = npt.NDArray[np.float64]


def parameters_from_osf(record: OsfRecord) -> FloatArray:
    """Our (10,) physical parameters from one OpenSeeFace record.

    The record's 68 landmarks in OSF numbering (66/67 = pupils from the gaze model, 58/62
    mouth corners, 50/55 lip mid points) and its own frame size go through
    ``parameters_from_landmarks``; OpenSeeFace's adaptive ``eye_open`` and ``features``
    values are not used (they are self-calibrating, not geometry). NaN everywhere when the
    pupils coincide (no usable face scale).
    """
    return parameters_from_landmarks(record.landmarks, record.frame_size, scheme="osf")


class OsfInput:
    """Sans-IO OpenSeeFace input: datagrams in, one (10,) parameter vector per frame out.

    ``face_id`` picks the face to follow; ``None`` follows the first face seen and, when a
    datagram does not hold it (the tracker lost and re-found the face under a new id),
    switches to that datagram's first face. A datagram that does not decode is dropped and
    counted in ``malformed`` (``last_error`` keeps why); records of other faces count in
    ``other_faces``; a record whose landmarks give no usable face scale counts in
    ``untracked`` and gives no vector. ``last_record`` is the record the last vector came
    from (for its ``time``, ``frame_size``...).
    """

    def __init__(self, face_id: int | None = None) -> None:
        self.face_id = face_id
        self._locked: int | None = face_id
        self.datagrams = 0
        self.records = 0
        self.frames = 0
        self.malformed = 0
        self.other_faces = 0
        self.untracked = 0
        self.last_error: str | None = None
        self.last_record: OsfRecord | None = None

    def counters(self) -> dict[str, int]:
        """The counters as a dict (for stats files)."""
        return {
            "datagrams": self.datagrams,
            "records": self.records,
            "frames": self.frames,
            "malformed": self.malformed,
            "other_faces": self.other_faces,
            "untracked": self.untracked,
        }

    def feed(self, datagram: bytes | bytearray | memoryview, now: float = 0.0) -> list[FloatArray]:
        """Take one UDP datagram; return the followed face's parameters (0 or 1 vectors).

        ``now`` is unused (OpenSeeFace records carry their own ``time``); it is there so
        that every input has the same signature.
        """
        self.datagrams += 1
        try:
            records = decode_osf(datagram)
        except ProtocolError as error:
            self.malformed += 1
            self.last_error = str(error)
            return []
        self.records += len(records)
        chosen = self._choose(records)
        self.other_faces += len(records) - (chosen is not None)
        if chosen is None:
            return []
        params = parameters_from_osf(chosen)
        if not np.isfinite(params).all():
            self.untracked += 1
            return []
        self.frames += 1
        self.last_record = chosen
        return [params]

    def _choose(self, records: list[OsfRecord]) -> OsfRecord | None:
        for record in records:
            if record.face_id == self._locked:
                return record
        if self.face_id is not None:
            return None
        self._locked = records[0].face_id
        return records[0]


class VmcInput:
    """Sans-IO VMC input with :class:`OsfInput`'s surface (a thin :class:`protocol.VmcReceiver`).

    ``feed(datagram)`` returns one (10,) vector per ``/VMC/Ext/Blend/Apply``; see
    ``protocol.VmcReceiver`` for what maps and what counts as malformed.
    """

    def __init__(self) -> None:
        self.receiver = VmcReceiver()

    @property
    def malformed(self) -> int:
        return self.receiver.malformed

    @property
    def last_error(self) -> str | None:
        return self.receiver.last_error

    def counters(self) -> dict[str, int]:
        return self.receiver.counters()

    def feed(self, datagram: bytes | bytearray | memoryview, now: float = 0.0) -> list[FloatArray]:
        """One vector per Apply in the datagram (``now`` unused: VMC carries no clock)."""
        return self.receiver.feed(datagram)


class OursInput:
    """Our own stream as an input (a thin ``ReceiverSession``), with the same surface.

    ``feed(datagram, now)`` returns the dequantised parameters of the tracked frames the
    datagram completed, in frame-clock order (``now``: arrival time, the clock the sender
    stamped with, for latency). ``last_latency_ms`` is the latest frame's estimate.
    """

    def __init__(self) -> None:
        self.session = ReceiverSession()
        self.untracked = 0
        self.last_latency_ms: float | None = None
        self.last_error: str | None = None

    @property
    def malformed(self) -> int:
        return self.session.counters.malformed

    def counters(self) -> dict[str, int]:
        c = self.session.counters
        return {
            "datagrams": c.datagrams,
            "frames": c.frames_decoded,
            "malformed": c.malformed,
            "lost": c.lost,
            "duplicates": c.duplicates,
            "late": c.late,
            "restarts": c.restarts,
            "untracked": self.untracked,
        }

    def feed(self, datagram: bytes | bytearray | memoryview, now: float = 0.0) -> list[FloatArray]:
        out: list[FloatArray] = []
        for event in self.session.receive_datagram(bytes(datagram), now):
            if isinstance(event, FrameReceived):
                self.last_latency_ms = event.latency_ms
                if event.tracked:
                    out.append(event.parameters())
                else:
                    self.untracked += 1
            elif isinstance(event, DatagramMalformed):
                self.last_error = event.reason
        return out
