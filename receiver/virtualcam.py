"""The ``virtualcam`` sink: frames to a virtual camera that Zoom, Meet, Discord and OBS see.

This file knows how to pace frames and hand them to a camera object; the camera is
``pyvirtualcam.Camera`` (the ``[virtualcam]`` extra: v4l2loopback on Linux, OBS Virtual
Camera on Windows and macOS), imported only when the sink opens without one given. A
test hands in its own camera (anything with ``send(frame)`` and ``close()``), so the
conversion and the pacing run up to the very call into pyvirtualcam without a device.

Frames reach the camera as (H, W, 3) uint8 RGB, C-contiguous (``Sink._rgb``: an RGBA
frame's alpha dropped; a camera has no alpha, so ``open_sink(..., alpha=True)`` refuses
it). ``write`` waits for the frame's slot of the rate (``Pacer``): a loop that renders
faster than ``fps`` is slowed to it, one that is late is not made to catch up in a
burst. A live receiver puts the sink behind ``receiver.clocked_sink.ClockedSink``, with
no lag, so the camera gets a steady ``fps`` (repeats when rendering is slower) and the
render loop never waits on it.

With no camera device, the sink fails in ``open_sink`` with one line naming the fix
(load v4l2loopback; install OBS and start its virtual camera once).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable
from typing import Any, ClassVar, Protocol

from inkface.receiver.sinks import Frame, Sink, SinkError

__all__ = ["Camera", "Pacer", "VirtualCameraSink", "camera_fix", "open_camera"]

logger = logging.getLogger(__name__)


class Camera(Protocol):
    """What the sink needs of a camera (``pyvirtualcam.Camera`` has it)."""

    def send(self, frame: Frame) -> None: ...

    def close(self) -> None: ...


def camera_fix(platform: str = sys.platform) -> str:
    """How to get a virtual camera device on ``platform``, in a few words."""
    if platform.startswith("linux"):
        return (
            "load v4l2loopback: sudo modprobe v4l2loopback devices=1 exclusive_caps=1 "
            'card_label="inkface" (package v4l2loopback-dkms)'
        )
    return "install OBS Studio (28 or later) and start its Virtual Camera once"


def open_camera(
    size: tuple[int, int], fps: float, device: str | None = None, platform: str = sys.platform
) -> Any:
    """A ``pyvirtualcam.Camera`` taking RGB frames; SinkError (one line) when it can't."""
    try:
        import pyvirtualcam
    except ModuleNotFoundError:
        raise SinkError(
            "the virtual camera needs pyvirtualcam: pip install 'inkface[virtualcam]'"
        ) from None
    width, height = size
    try:
        return pyvirtualcam.Camera(
            width, height, fps, fmt=pyvirtualcam.PixelFormat.RGB, device=device
        )
    except (RuntimeError, ValueError, OSError) as error:
        where = f" {device}" if device else ""
        raise SinkError(
            f"no virtual camera{where}: {_reason(error)}; {camera_fix(platform)}"
        ) from None


def _reason(error: BaseException) -> str:
    """pyvirtualcam's reason, short: the first sentence of each backend's line."""
    reasons = []
    for line in str(error).splitlines():
        backend, _, text = line.partition(" backend: ")
        text = text if backend.startswith("'") and text else line
        reasons.append(text.split(". ")[0].rstrip("."))
    return "; ".join(reason for reason in reasons if reason) or type(error).__name__


class Pacer:
    """Slots of ``1 / fps``: ``wait()`` returns at the next slot (sleeping until it when
    early); a caller more than a slot late starts the slots again from now."""

    def __init__(
        self,
        fps: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period = 1.0 / fps
        self._clock, self._sleep = clock, sleep
        self._next: float | None = None
        self.waited_s = 0.0
        """Seconds slept in all (a test's measure of the pacing)."""

    def wait(self) -> None:
        now = self._clock()
        if self._next is None or now - self._next > self.period:
            self._next = now  # the first frame, or far behind: no burst to catch up
        elif now < self._next:
            self._sleep(self._next - now)
            self.waited_s += self._next - now
        self._next += self.period


class VirtualCameraSink(Sink):
    """Frames to a virtual camera at ``fps`` (``camera=``: a camera object to use; by
    default ``open_camera(size, fps, device)``); ``close()`` closes the camera."""

    realtime: ClassVar[bool] = True

    def __init__(
        self,
        size: tuple[int, int],
        fps: float,
        device: str | None = None,
        camera: Camera | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        super().__init__(size, fps)
        self._camera: Camera = camera if camera is not None else open_camera(size, fps, device)
        self.device = str(getattr(self._camera, "device", device or "the virtual camera"))
        self.description = f"virtual camera {self.device}"
        self.pacer = Pacer(fps, clock, sleep)
        self._last: Frame | None = None
        logger.info("sending %dx%d at %g fps to %s", *self.size, self.fps, self.device)

    def _write(self, rgb: Frame) -> None:
        self._last = rgb
        self._send(rgb)

    def _hold(self) -> None:
        assert self._last is not None  # Sink.hold: only after a frame
        self._send(self._last)

    def _send(self, rgb: Frame) -> None:
        self.pacer.wait()
        try:
            self._camera.send(rgb)
        except (RuntimeError, ValueError, OSError) as error:
            raise SinkError(f"{self.description}: {error}") from error

    def _close(self) -> None:
        self._camera.close()
