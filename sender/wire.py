"""The sender's wire side: decimation and the payload formats, behind one interface.

This file knows which protocol pieces make a stream (averaging decimator, a SenderSession
of our ten parameters or of FAP frames for ``--format fap``, VMC bundles for
``--output vmc``, the optional signer, rate control on a slow line) and the choices of
frames per datagram and key interval; the sequencing and the bytes are the protocol's.
It knows nothing about sockets, threads or video.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    AUTH_TAG_BYTES,
    KIND_FAP,
    NEUTRAL,
    SenderSession,
    SenderSessionConfig,
    Signer,
    fap_frame_from_parameters,
    key_datagram_bytes,
    quantise,
    vmc_bundles,
)
from inkface.protocol import Decimator as AveragingDecimator
from inkface.sender._rate import RateControl, latency_budget_s

__all__ = [
    "Encoder",
    "FrameDecimator",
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
"""(parameters (10,) or None, tracked, capture time s)."""


class FrameDecimator(Protocol):
    """Source frames with their capture times in, stream frames out (``make_decimator``)."""

    def push(self, params: FloatArray | None, tracked: bool, now: float) -> list[Frame]: ...

    def flush(self) -> list[Frame]: ...


class Encoder(Protocol):
    """Frames in, (the codes the frame was sent as, the datagrams to send now) out."""

    def encode(
        self, params: FloatArray | None, tracked: bool, now: float
    ) -> tuple[npt.NDArray[np.uint8], list[bytes]]: ...

    def flush(self, now: float) -> list[bytes]: ...


class _TimedDecimator:
    """``protocol.Decimator`` with capture times: an output frame's time is its group's
    last capture time (when it could first be sent)."""

    def __init__(self, factor: int) -> None:
        self._inner = AveragingDecimator(factor)

    def push(self, params: FloatArray | None, tracked: bool, now: float) -> list[Frame]:
        out = self._inner.push(params, tracked and params is not None)
        if out is None:
            return []
        values, ok = out
        return [(np.asarray(values, np.float64) if ok else None, bool(ok), now)]

    def flush(self) -> list[Frame]:
        self._inner.reset()
        return []


def make_decimator(factor: int) -> FrameDecimator:
    """The protocol's averaging decimator (``protocol.Decimator``), with capture times.

    An output frame's time is its group's last capture time (when it could first be
    sent); a partial group at the end is dropped, as the protocol specifies.
    """
    return _TimedDecimator(factor)


def frames_per_datagram(fps: float, authenticated: bool) -> int:
    """Frames per datagram: 1 for the lowest latency; with a 32-bit tag per datagram, 3 at
    30 and 10 fps, 2 at 15 fps, to fit 2400 / 800 baud (docs/protocol.md, section 8)."""
    if not authenticated:
        return 1
    return 2 if 12 < fps <= 20 else 3


SLOW_LINE_KEY_S = 20.0


def key_interval(fps: float, link_baud: float | None = None, authenticated: bool = False) -> int:
    """Frames between key datagrams: one second's worth, or 20 s worth on a paced line
    where a key datagram alone outlasts the latency budget (800 baud: 21 bytes = 210 ms).

    Keys are for receivers that join a running stream and to re-anchor the latency
    estimate; losses are repaired by the refresh slots of the delta datagrams within 16
    datagrams (docs/protocol.md 4.3), so on a slow line rare keys cost little.
    """
    frames = max(1, round(fps))
    if link_baud:
        key_s = 8 * key_datagram_bytes(authenticated) / link_baud
        if key_s > latency_budget_s(fps) + 1e-9:
            frames = max(1, round(fps * SLOW_LINE_KEY_S))
    return frames


class _OursEncoder:
    """Our parameter frames (payload kind 0); on a paced serial line (``link_baud``, one
    frame a datagram) through RateControl, and with one startup key instead of two, the
    second sent as soon as the line is idle."""

    def __init__(
        self,
        fps: float,
        per_datagram: int | None,
        keys: int | None,
        signer: Signer | None,
        link_baud: float | None = None,
    ) -> None:
        per = per_datagram or frames_per_datagram(fps, signer is not None)
        paced = bool(link_baud) and per == 1
        keys = keys or key_interval(fps, link_baud if paced else None, signer is not None)
        self.session = SenderSession(
            SenderSessionConfig(
                fps=fps, frames_per_datagram=per, key_interval=keys, startup_keys=1 if paced else 2
            ),
            authenticator=signer,
        )
        # on a slow line the second startup key waits until the first has left it
        self._spare_key = paced
        self._last = quantise(NEUTRAL)
        self.rate = (
            RateControl(
                link_baud,
                max_latency_s=latency_budget_s(fps),
                tag_bytes=AUTH_TAG_BYTES if signer else 0,
            )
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
    """FAP frames (payload kind 1) through a SenderSession: every frame stands alone; a
    key datagram (with the stream block) every ``keys`` frames and the first two."""

    def __init__(
        self, fps: float, per_datagram: int | None, keys: int | None, signer: Signer | None
    ) -> None:
        self.session = SenderSession(
            SenderSessionConfig(
                fps=fps,
                frames_per_datagram=per_datagram or 1,
                key_interval=keys or key_interval(fps),
                kind=KIND_FAP,
            ),
            authenticator=signer,
        )
        self._last = quantise(NEUTRAL)

    def encode(
        self, params: FloatArray | None, tracked: bool, now: float
    ) -> tuple[npt.NDArray[np.uint8], list[bytes]]:
        frame = None
        if tracked and params is not None:
            frame = fap_frame_from_parameters(params)
            self._last = quantise(params)
        return self._last.copy(), self.session.push_fap(frame, now)

    def flush(self, now: float) -> list[bytes]:
        return self.session.flush()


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
    clock: Callable[[], float] | None = None,
    link_baud: float | None = None,
) -> Encoder:
    """The encoder for ``--format`` (``ours`` or ``fap``), signing when ``key`` is given;
    ``link_baud``: rate control for a serial link of that many bits/s (``RateControl``)."""
    signer = Signer(key, clock=clock) if key is not None else None
    if fmt == "fap":
        return _FapEncoder(fps, per_datagram, keys, signer)
    if fmt != "ours":
        raise ValueError(f"format {fmt!r}: expected 'ours' or 'fap'")
    return _OursEncoder(fps, per_datagram, keys, signer, link_baud)
