"""The sender's wire side: decimation and the payload formats, behind one interface.

This file knows which protocol pieces make a stream (averaging decimator, SenderSession
for our ten parameters, FAP datagrams for ``--format fap``, VMC bundles for
``--output vmc``, the optional authenticator);
it knows nothing about sockets, threads or video.
"""

from __future__ import annotations

import math
import secrets
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    NEUTRAL,
    PARAM_COUNT,
    SenderSession,
    SenderSessionConfig,
    quantise,
)
from inkface.protocol._auth import Signer
from inkface.protocol._datagram import (
    AUTH_TAG_BYTES,
    CLOCK_MODULUS,
    HEADER_BYTES,
    SEQ_MODULUS,
    STREAM_BLOCK_BYTES,
    TIMESTAMP_MODULUS,
    StreamInfo,
)
from inkface.sender._rate import RateControl, latency_budget_s

__all__ = [
    "Decimator",
    "Encoder",
    "RateControl",
    "VmcEncoder",
    "make_decimator",
    "make_encoder",
    "frames_per_datagram",
    "key_interval",
    "latency_budget_s",
]

FloatArray = npt.NDArray[np.float64]
Frame = tuple[FloatArray | None, bool, float]


class Decimator(Protocol):
    def push(self, params: FloatArray | None, tracked: bool, now: float) -> list[Frame]: ...

    def flush(self) -> list[Frame]: ...


class Encoder(Protocol):
    def encode(
        self, params: FloatArray | None, tracked: bool, now: float
    ) -> tuple[npt.NDArray[np.uint8], list[bytes]]: ...

    def flush(self, now: float) -> list[bytes]: ...


def make_decimator(factor: int) -> Decimator:
    """The protocol's averaging decimator (``protocol.Decimator``), with capture times.

    An output frame's time is its group's last capture time (when it could first be
    sent); a partial group at the end is dropped, as the protocol specifies.
    """
    from inkface.protocol import Decimator as ProtocolDecimator

    inner = ProtocolDecimator(factor)

    class _Timed:
        def push(self, params: FloatArray | None, tracked: bool, now: float) -> list[Frame]:
            out = inner.push(params, tracked and params is not None)
            if out is None:
                return []
            values, ok = out
            return [(np.asarray(values, np.float64) if ok else None, bool(ok), now)]

        def flush(self) -> list[Frame]:
            inner.reset()
            return []

    return _Timed()


def frames_per_datagram(fps: float, authenticated: bool) -> int:
    """Frames per datagram: 1 for the lowest latency; with a 32-bit tag per datagram, 3 at
    30 and 10 fps, 2 at 15 fps, to fit 2400 / 800 baud (docs/protocol.md, section 8)."""
    if not authenticated:
        return 1
    return 2 if 12 < fps <= 20 else 3


KEY_DATAGRAM_BYTES = HEADER_BYTES + STREAM_BLOCK_BYTES + (1 + 8 * PARAM_COUNT + 7) // 8
"""21: header, stream block, one key frame (docs/protocol.md 3.7)."""
SLOW_LINE_KEY_S = 20.0


def key_interval(fps: float, link_baud: float | None = None, tag_bytes: int = 0) -> int:
    """Frames between key datagrams: one second's worth, or 20 s worth on a paced line
    where a key datagram alone outlasts the latency budget (800 baud: 21 bytes = 210 ms).

    Keys are for receivers that join a running stream and to re-anchor the latency
    estimate; losses are repaired by the refresh slots of the delta datagrams within 16
    datagrams (docs/protocol.md 4.3), so on a slow line rare keys cost little.
    """
    frames = max(1, round(fps))
    if link_baud:
        key_s = 8 * (KEY_DATAGRAM_BYTES + tag_bytes) / link_baud
        if key_s > latency_budget_s(fps) + 1e-9:
            frames = max(1, round(fps * SLOW_LINE_KEY_S))
    return frames


class _OursEncoder:
    def __init__(
        self,
        fps: float,
        key: bytes | None,
        per_datagram: int | None,
        keys: int | None,
        signer: Signer | None,
        link_baud: float | None = None,
    ) -> None:
        per = per_datagram or frames_per_datagram(fps, key is not None)
        paced = bool(link_baud) and per == 1
        tag_bytes = AUTH_TAG_BYTES if signer else 0
        self.session = SenderSession(
            SenderSessionConfig(
                fps=fps,
                frames_per_datagram=per,
                key_interval=keys or key_interval(fps, link_baud if paced else None, tag_bytes),
                startup_keys=1 if paced else 2,
            ),
            authenticator=signer,
        )
        # on a slow line the second startup key waits until the first has left it
        self._spare_key = paced
        self._last = quantise(NEUTRAL)
        self.rate = (
            RateControl(link_baud, max_latency_s=latency_budget_s(fps), tag_bytes=tag_bytes)
            if link_baud and paced
            else None
        )

    def encode(
        self, params: FloatArray | None, tracked: bool, now: float
    ) -> tuple[npt.NDArray[np.uint8], list[bytes]]:
        started = self.session.counters.datagrams > 0
        if self.rate is not None and self._spare_key and started and self.rate.idle(now):
            self.session.request_key()
            self._spare_key = False
        refresh = True
        if tracked and params is not None:
            exact = quantise(params)
            if self.rate is None or self.session.key_due:  # absolute codes: exact, same bits
                self._last = exact
            else:
                self._last, refresh = self.rate.choose(self._last, exact, now, self.session.seq)
        datagrams = self.session.push(
            self._last, tracked and params is not None, now, refresh=refresh
        )
        if self.rate is not None:
            for data in datagrams:
                self.rate.sent(data, now)
        return self._last.copy(), datagrams

    def flush(self, now: float) -> list[bytes]:
        return self.session.flush()


class _FapEncoder:
    """FAP datagrams (payload kind 1): every frame stands alone; a key datagram (with the
    stream block) every ``keys`` frames and the first two."""

    def __init__(
        self, fps: float, per_datagram: int | None, keys: int | None, signer: Signer | None
    ) -> None:
        self.fps = fps
        self.per = per_datagram or 1
        self.keys = keys or key_interval(fps)
        self.stream_id = secrets.randbelow(256)
        self._signer = signer
        self._seq = 0
        self._clock = 0
        self._last_key: int | None = None
        self._sent_keys = 0
        self._batch: list[tuple[Any, float]] = []
        self._last = quantise(NEUTRAL)

    def encode(
        self, params: FloatArray | None, tracked: bool, now: float
    ) -> tuple[npt.NDArray[np.uint8], list[bytes]]:
        from inkface.protocol._fap_packet import fap_frame_from_parameters

        frame = None
        if tracked and params is not None:
            frame = fap_frame_from_parameters(params)
            self._last = quantise(params)
        self._batch.append((frame, now))
        return self._last.copy(), (self.flush(now) if len(self._batch) >= self.per else [])

    def flush(self, now: float) -> list[bytes]:
        from inkface.protocol._fap_packet import FapDatagram, encode_fap_datagram

        if not self._batch:
            return []
        key = (
            self._sent_keys < 2
            or self._last_key is None
            or self._clock - self._last_key >= self.keys
        )
        stream = (
            StreamInfo(
                self.stream_id,
                round(self.fps * 100),
                self._clock % CLOCK_MODULUS,
                math.floor(self._batch[0][1] * 1000) % TIMESTAMP_MODULUS,
            )
            if key
            else None
        )
        tag = bytes(AUTH_TAG_BYTES) if self._signer is not None else None
        data = encode_fap_datagram(
            FapDatagram(self._seq, tuple(f for f, _ in self._batch), stream, tag)
        )
        if self._signer is not None:
            data = data[:-AUTH_TAG_BYTES] + self._signer(data[:-AUTH_TAG_BYTES])
        if key:
            self._last_key = self._clock
            self._sent_keys += 1
        self._clock += len(self._batch)
        self._seq = (self._seq + 1) % SEQ_MODULUS
        self._batch = []
        return [data]


class VmcEncoder:
    """``--output vmc``: each tracked frame as VMC blendshape bundles (``protocol.vmc_bundles``,
    each <= 1200 bytes, the last ending with ``/VMC/Ext/Blend/Apply``); an untracked frame
    sends nothing (the avatar holds its last expression). ``frames_sent`` counts the frames
    that went out, one Apply each."""

    def __init__(
        self, shapes: tuple[str, ...] = ("vrm", "arkit"), emotions: bool = False, head: bool = False
    ) -> None:
        self.shapes, self.emotions, self.head = shapes, emotions, head
        self.frames_sent = 0
        self._last = quantise(NEUTRAL)

    def encode(
        self, params: FloatArray | None, tracked: bool, now: float
    ) -> tuple[npt.NDArray[np.uint8], list[bytes]]:
        from inkface.protocol import vmc_bundles

        if not tracked or params is None:
            return self._last.copy(), []
        self._last = quantise(params)
        bundles = vmc_bundles(params, shapes=self.shapes, emotions=self.emotions, head=self.head)
        self.frames_sent += 1
        return self._last.copy(), bundles

    def flush(self, now: float) -> list[bytes]:
        return []


def make_encoder(
    fps: float,
    fmt: str = "ours",
    key: bytes | None = None,
    *,
    per_datagram: int | None = None,
    keys: int | None = None,
    clock: Any = None,
    link_baud: float | None = None,
) -> Encoder:
    """The encoder for ``--format`` (``ours`` or ``fap``), signing when ``key`` is given;
    ``link_baud``: rate control for a serial link of that many bits/s (``RateControl``)."""
    signer = Signer(key, clock=clock) if key is not None else None
    if fmt == "fap":
        return _FapEncoder(fps, per_datagram, keys, signer)
    if fmt != "ours":
        raise ValueError(f"format {fmt!r}: expected 'ours' or 'fap'")
    return _OursEncoder(fps, key, per_datagram, keys, signer, link_baud)
