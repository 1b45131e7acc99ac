"""The bridge's sans-IO core: one config, input decoders in, our stream or VMC out.

This file knows the relay rules (hold, idle, peer locking, which frame goes out when);
it knows nothing about sockets, signals or the clock: every time is passed in.
``inkface.commands.bridge`` owns the sockets and the command line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    InkfaceError,
    OsfInput,
    OursInput,
    SenderSession,
    SenderSessionConfig,
    VmcInput,
    check_output,
    vmc_bundles,
)

__all__ = ["BridgeConfig", "BridgeCore", "BridgeError", "Format", "Source"]

FloatArray = npt.NDArray[np.float64]
Source = Literal["osf", "vmc", "ours"]
Format = Literal["ours", "vmc"]


class BridgeError(InkfaceError):
    """A bridge that cannot run as asked (bad address, bad combination of options)."""


@dataclass(frozen=True, slots=True)
class BridgeConfig:
    """Everything ``inkface bridge`` can be told."""

    source: Source
    """What arrives on ``listen``: OpenSeeFace datagrams, VMC (OSC) or our stream."""
    listen: tuple[str, int]
    """Local UDP address to bind (port 0: any free port; see ``BridgeDaemon.address``)."""
    to: tuple[str, int]
    """Where the output goes."""
    format: Format = "ours"
    """Output: our 80-bit stream or VMC blendshapes."""
    fps: float = 30.0
    """Our stream's frame rate (``format="ours"``): one frame per tick."""
    hold: float = 0.5
    """Seconds an input frame stays fresh; a tick after that sends an untracked frame."""
    idle: float = 2.0
    """Seconds without input after which our stream goes quiet (a new one starts later)."""
    face_id: int | None = None
    """OpenSeeFace face to follow; None: the first one seen."""
    vmc_shapes: tuple[str, ...] = ("vrm", "arkit")
    """VMC output name sets: VRM presets and/or the 52 ARKit blendshapes."""
    vmc_emotions: bool = False
    """Also send the VRM Joy/Sorrow/Angry presets (many models close their eyes on Joy)."""
    vmc_head: bool = False
    """Also send the Head bone's rotation (head roll)."""
    frames: int | None = None
    """Stop after this many frames sent. Default: run until a signal."""
    duration: float | None = None
    """Stop after this many seconds. Default: run until a signal."""
    stats_json: Path | None = None
    """Write the counters here (atomically) every second and at exit."""

    def __post_init__(self) -> None:
        if self.source == self.format:
            raise BridgeError(f"bridge {self.source} --format {self.format} would relay to itself")
        if not 0.5 <= self.fps <= 240:
            raise BridgeError(f"--fps is {self.fps}, it must be 0.5..240")
        if not self.idle > 0:
            raise BridgeError(f"--idle is {self.idle}, it must be positive")
        if self.hold <= 0 or self.idle < self.hold:
            raise BridgeError(f"--hold {self.hold} must be > 0 and at most --idle {self.idle}")
        unknown = set(self.vmc_shapes) - {"vrm", "arkit"}
        if unknown or not self.vmc_shapes:
            raise BridgeError(
                f"--vmc-shapes {','.join(self.vmc_shapes)}: use vrm, arkit or vrm,arkit"
            )
        if self.frames is not None and self.frames < 1:
            raise BridgeError(f"--frames is {self.frames}, it must be at least 1")
        if self.duration is not None and self.duration <= 0:
            raise BridgeError(f"--duration is {self.duration}, it must be positive")
        if self.stats_json is not None:
            check_output(self.stats_json, "stats")


class _Input(Protocol):
    @property
    def malformed(self) -> int: ...

    @property
    def last_error(self) -> str | None: ...

    def feed(
        self, datagram: bytes | bytearray | memoryview, now: float = 0.0
    ) -> list[FloatArray]: ...

    def counters(self) -> dict[str, int]: ...


def _make_input(config: BridgeConfig) -> _Input:
    if config.source == "osf":
        return OsfInput(face_id=config.face_id)
    if config.source == "vmc":
        return VmcInput()
    return OursInput()


class BridgeCore:
    """The relay without sockets or clocks: datagrams and times in, datagrams out.

    ``receive(datagram, sender, wall, mono)`` takes one input datagram (``sender`` its
    address, ``wall`` the ``time.time()`` it arrived, ``mono`` a monotonic time) and returns
    what to send now (VMC output). ``next_tick()`` is the monotonic time of the next
    stream frame (None while quiet) and ``tick(wall, mono)`` produces it (our output).
    """

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        self.input = _make_input(config)
        self.peer: tuple[str, int] | None = None
        self._peer_mono = -math.inf
        self.foreign = 0
        self.frames_in = 0
        self.frames_out = 0
        self.untracked_out = 0
        self.superseded = 0
        self.datagrams_out = 0
        self.bytes_out = 0
        self.streams = 0
        self._session: SenderSession | None = None
        self._latest: FloatArray | None = None
        self._latest_mono = -math.inf
        self._latest_used = True
        self._next_tick: float | None = None

    # -- input

    def receive(
        self, datagram: bytes, sender: tuple[str, int], wall: float, mono: float
    ) -> list[bytes]:
        if self.peer is None or (sender != self.peer and mono - self._peer_mono > self.config.idle):
            self.peer = sender  # the first sender, or a new one after the old one fell silent
        elif sender != self.peer:
            self.foreign += 1
            return []
        self._peer_mono = mono
        frames = self.input.feed(datagram, wall)
        self.frames_in += len(frames)
        if not frames:
            return []
        if self.config.format == "vmc":
            out: list[bytes] = []
            for params in frames:
                out.extend(self._vmc(params))
            return out
        self.superseded += len(frames) - 1 + (0 if self._latest_used else 1)
        self._latest, self._latest_mono, self._latest_used = frames[-1], mono, False
        if self._next_tick is None:  # first input, or input again after going quiet
            if self._session is None:
                self._session = SenderSession(SenderSessionConfig(fps=self.config.fps))
            else:
                self._session.restart()
            self.streams += 1
            self._next_tick = mono
        return []

    def _vmc(self, params: FloatArray) -> list[bytes]:
        c = self.config
        bundles = vmc_bundles(params, shapes=c.vmc_shapes, emotions=c.vmc_emotions, head=c.vmc_head)
        self.frames_out += 1
        return self._account(bundles)

    # -- our stream

    def next_tick(self) -> float | None:
        return self._next_tick

    def tick(self, wall: float, mono: float) -> list[bytes]:
        """The stream frame due at ``mono`` (call when ``mono >= next_tick()``)."""
        if self._next_tick is None or self._session is None or mono < self._next_tick:
            return []
        age = mono - self._latest_mono
        if age > self.config.idle:
            self._next_tick = None
            return self._account(self._session.flush())
        period = 1.0 / self.config.fps
        self._next_tick += period
        if self._next_tick < mono - period:  # fell behind (a stalled loop): skip, no burst
            self._next_tick = mono + period
        fresh = age <= self.config.hold and self._latest is not None
        if fresh:
            datagrams = self._session.push_parameters(self._latest, True, wall)
            self._latest_used = True
        else:
            datagrams = self._session.push_parameters(None, False, wall)
            self.untracked_out += 1
        self.frames_out += 1
        return self._account(datagrams)

    def flush(self) -> list[bytes]:
        return self._account(self._session.flush()) if self._session is not None else []

    def _account(self, datagrams: list[bytes]) -> list[bytes]:
        self.datagrams_out += len(datagrams)
        self.bytes_out += sum(len(d) for d in datagrams)
        return datagrams

    # -- counters

    def counters(self) -> dict[str, Any]:
        return {
            "source": self.config.source,
            "format": self.config.format,
            "input": self.input.counters(),
            "malformed": self.input.malformed,
            "foreign": self.foreign,
            "frames_in": self.frames_in,
            "frames_out": self.frames_out,
            "untracked_out": self.untracked_out,
            "dropped": self.superseded,
            "datagrams_out": self.datagrams_out,
            "bytes_out": self.bytes_out,
            "streams": self.streams,
            "last_error": self.input.last_error,
        }
