"""``inkface send``'s configuration: one frozen dataclass and the checks it makes.

This file knows what each option means and which values and combinations make sense;
it knows nothing about capture, tracking or sockets (``sender/daemon.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from inkface.protocol import InkfaceError
from inkface.sender._record import check_record_path

__all__ = ["SendError", "SenderConfig"]


class SendError(InkfaceError):
    """A sender that cannot run as asked (a combination of options that means nothing)."""


@dataclass(frozen=True, slots=True)
class SenderConfig:
    """Everything ``inkface send`` can be told."""

    source: str | None
    """Video file, image folder, webcam index, or ``sample`` (the built-in sample video);
    None: no camera, the voice (``audio``) alone drives the face."""
    to: tuple[str, int]
    """Receiver's UDP address."""
    fps: int = 30
    """Stream rate: 30, 15 or 10 frames/s; the source rate is averaged down to it."""
    record: Path | None = None
    """Also write the frames sent as an ``.ifp`` recording here: checked when the config is
    made (FileError), created when the daemon is, written as the frames go and handed to
    the OS at least every ``daemon.RECORD_FLUSH_S`` (a SIGKILL leaves a truncated
    recording of all but the last moments), finished with its end record at exit. A run
    that ends because the source failed, or that sent nothing, leaves no recording."""
    profile: Path | None = None
    """Calibration profile for the tracker (created when missing). Default none."""
    realtime: bool | None = None
    """Pace file sources at their frame rate; None = yes for files (webcams are live)."""
    format: Literal["ours", "fap"] = "ours"
    """Wire payload: the ten parameters ("ours") or MPEG-4 FAP frames ("fap")."""
    key: bytes | None = None
    """Pre-shared key: authenticate every datagram (truncated HMAC). Default none."""
    key_interval: int | None = None
    """Frames between key datagrams (stream identity and absolute codes: a receiver can
    join there; losses are repaired by the refresh slots). Default one second, 20 s on a
    slow paced line (``sender.wire.key_interval``)."""
    link_baud: float | None = None
    """Rate control for a serial link of this many bits/s of UDP payload: keep each
    frame's delay on it under max(70 ms, 0.7 frame intervals) by coarsening changes
    while it is busy (deadband, then slew limits: ``sender._rate.RateControl``).
    Default none: every frame exact."""
    queue_frames: int = 2
    """Capture -> tracker queue bound (frames); the oldest is dropped when full. Default 2:
    under overload each queued frame adds a frame period of latency (4 frames measured
    138 ms capture-to-tracked p50 beside two busy processes, 2 frames 77 ms), and the
    frames dropped are filled in the stream between their neighbours."""
    max_frames: int | None = None
    """Stop after this many source frames. Default: the whole source."""
    status: bool = False
    """Print a status line (fps, tracking, bit/s, frames) to standard error."""
    output: Literal["ours", "vmc"] = "ours"
    """What goes to ``to``: our stream (in ``format``) or VMC blendshape bundles (OSC, for
    VSeeFace/Warudo/VNyan; ``sender.wire.VmcEncoder``: tracked frames only, no key, no
    rate control). Default ours."""
    vmc_shapes: tuple[str, ...] = ("vrm", "arkit")
    """``output="vmc"``: name sets sent, VRM presets and/or the 52 ARKit blendshapes."""
    vmc_emotions: bool = False
    """``output="vmc"``: also send VRM Joy/Sorrow/Angry. Default no."""
    vmc_head: bool = False
    """``output="vmc"``: also send the Head bone's rotation (roll). Default no."""
    audio: str | None = None
    """A sound file or input device whose voice drives the mouth (``sender._send_voice``).
    Default none."""
    mouth: Literal["audio", "camera", "mix"] | None = None
    """With ``audio`` and a camera: who drives the mouth (``sender._send_voice.mouth_of``).
    Default ``audio`` when there is audio."""

    def __post_init__(self) -> None:
        problems = _config_problems(self)
        if problems:
            raise SendError("; ".join(problems))
        if self.record is not None:
            check_record_path(self.record)  # a bad --record fails now, not after the session


def _number_problems(config: SenderConfig) -> list[str]:
    """Numeric options out of range, named as their flags."""
    checks = (
        ("--fps", config.fps, config.fps in (30, 15, 10), "30, 15 or 10"),
        ("--frames", config.max_frames, _at_least_1(config.max_frames), "1 or more"),
        ("--key-interval", config.key_interval, _at_least_1(config.key_interval), "1 or more"),
        ("--link-baud", config.link_baud, _positive(config.link_baud), "a positive number"),
        ("queue_frames", config.queue_frames, config.queue_frames >= 1, "1 or more"),
    )
    return [
        f"{flag} is {value:g}, it must be {limit}" for flag, value, ok, limit in checks if not ok
    ]


def _at_least_1(value: int | None) -> bool:
    return value is None or value >= 1


def _positive(value: float | None) -> bool:
    return value is None or (math.isfinite(value) and value > 0)


def _config_problems(config: SenderConfig) -> list[str]:
    """What makes no sense in ``config`` (--output and --format combine as documented)."""
    numbers = _number_problems(config) + _voice_problems(config)
    if numbers:
        return numbers
    if config.output not in ("ours", "vmc"):
        return [f"--output {config.output}: use ours or vmc"]
    if config.output == "ours":
        vmc_set = config.vmc_shapes != ("vrm", "arkit") or config.vmc_emotions or config.vmc_head
        return ["--vmc-shapes/--vmc-emotions/--vmc-head need --output vmc"] if vmc_set else []
    refused = {
        "--format fap": config.format == "fap",
        "--key-file": config.key is not None,
        "--key-interval": config.key_interval is not None,
        "--link-baud": config.link_baud is not None,
    }
    flags = ", ".join(flag for flag, given in refused.items() if given)
    problems = (
        [f"{flags}: for --output ours only (VMC has no FAPs, keys or rate control)"]
        if flags
        else []
    )
    if not config.vmc_shapes or set(config.vmc_shapes) - {"vrm", "arkit"}:
        problems.append(f"--vmc-shapes {','.join(config.vmc_shapes)}: use vrm, arkit or vrm,arkit")
    return problems


def _voice_problems(config: SenderConfig) -> list[str]:
    """``--audio`` and ``--mouth`` that make no sense together or with the source."""
    if config.source is None and config.audio is None:
        return ["give a SOURCE (camera or video), --audio FILE|DEVICE, or both"]
    if config.mouth is None:
        return []
    if config.mouth not in ("audio", "camera", "mix"):
        return [f"--mouth {config.mouth}: use audio, camera or mix"]
    if config.audio is None:
        return [f"--mouth {config.mouth} needs --audio FILE|DEVICE"]
    if config.source is None and config.mouth != "audio":
        return [f"--mouth {config.mouth} needs a camera or video SOURCE beside --audio"]
    return []
