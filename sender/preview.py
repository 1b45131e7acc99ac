"""``inkface send --preview``: a window with the camera image and the tracked features.

The sender has no GL renderer, so this is its own small pyglet window (the receiver's
``receiver/window.py`` is the model; sender must not import receiver). It never slows the
tracker: ``offer(frame, measurement)`` only stores references in a one-slot mailbox (a
newer frame replaces one not shown yet) and returns; the window thread draws the
Figure-4 overlay (``overlay.draw_measurement``) with the fps and the tracking state,
uploads it and swaps, at its own pace and at most ``MAX_FPS`` times a second. Frames it
had no time for are never drawn.

Opening fails at once with a ``PreviewError`` when there is no display. Closing the
window (the close button, Escape) calls ``on_close`` (the send command stops the
sender). ``window_id`` is the X11 window id, so a test can read the screen back.

This file knows windows and drawing; it knows nothing about tracking or sockets.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError
from inkface.sender.overlay import draw_measurement

__all__ = ["PreviewError", "PreviewWindow", "preview_label"]

Frame = npt.NDArray[np.uint8]

_OPEN_TIMEOUT_S = 20.0
_FPS_WINDOW_S = 2.0
MAX_FPS = 30.0
"""The preview draws at most this often (a camera's rate); newer frames replace older."""


class PreviewError(InkfaceError):
    """The preview window cannot open (no display) or failed (one line)."""


def preview_label(fps: float, measurement: Any) -> str:
    """The text drawn on the preview: ``12.3 fps | tracking ok`` / ``... | no face``."""
    state = "ok" if getattr(measurement, "tracked", False) else "no face"
    return f"{fps:4.1f} fps | tracking {state}"


class PreviewWindow:
    """A window of the first frame's size showing the newest offered frame, overlaid."""

    def __init__(
        self,
        size: tuple[int, int],
        *,
        title: str = "inkface send",
        on_close: Callable[[], None] | None = None,
    ) -> None:
        display = os.environ.get("DISPLAY")
        if not display:
            raise PreviewError(
                "--preview needs a display, and DISPLAY is not set (run under an X server "
                "or xvfb-run, or leave --preview out)"
            )
        _import_pyglet()  # here, so a missing extra is the CLI's one-line message
        self.size = size
        self.title = title
        self.window_id = 0
        self._on_close = on_close
        self._lock = threading.Condition()
        self._pending: tuple[Frame, Any] | None = None
        self._offered = 0
        self._shown = 0
        self._offer_times: deque[float] = deque()
        self._stop = False
        self._closed_by_user = False
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._main, name="inkface-preview", daemon=True)
        self._thread.start()
        if not self._ready.wait(_OPEN_TIMEOUT_S):
            self.close()
            raise PreviewError(f"the preview window did not open on display {display!r}")
        if self._error is not None:
            self._thread.join(timeout=5)
            if type(self._error).__name__ == "NoSuchDisplayException":
                raise PreviewError(f"--preview: no X server answers on display {display!r}")
            raise PreviewError(f"--preview: cannot open a window: {_one_line(self._error)}")

    # -- the tracker's side: never waits ----------------------------------------------
    def offer(self, frame: Frame, measurement: Any) -> None:
        """The newest tracked frame (BGR) and its measurement; returns at once."""
        now = time.monotonic()
        with self._lock:
            if self._stop or self._closed_by_user:
                return
            self._pending = (frame, measurement)
            self._offered += 1
            self._offer_times.append(now)
            while self._offer_times and now - self._offer_times[0] > _FPS_WINDOW_S:
                self._offer_times.popleft()
            self._lock.notify_all()

    @property
    def fps(self) -> float:
        """Tracked frames per second over the last two seconds."""
        with self._lock:
            times = list(self._offer_times)
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    @property
    def frames_shown(self) -> int:
        with self._lock:
            return self._shown

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until the newest offered frame is on screen (for tests)."""
        with self._lock:
            return self._lock.wait_for(
                lambda: self._shown >= self._offered or self._error is not None, timeout
            ) and (self._shown >= self._offered)

    def close(self) -> None:
        """Close the window and end its thread; idempotent."""
        with self._lock:
            self._stop = True
            self._lock.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=10)

    def __enter__(self) -> PreviewWindow:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the window thread --------------------------------------------------------------
    def _main(self) -> None:
        try:
            window, texture, gl = self._open()
        except BaseException as error:  # noqa: BLE001 - reported to the opening thread
            self._error = error
            self._ready.set()
            return
        self._ready.set()
        try:
            self._loop(window, texture, gl)
        except BaseException as error:  # noqa: BLE001 - the sender goes on without it
            with self._lock:
                self._error = error
                self._lock.notify_all()
        finally:
            with contextlib.suppress(Exception):  # closing anyway
                window.close()

    def _open(self) -> tuple[Any, Any, Any]:
        _import_pyglet()
        import pyglet
        import pyglet.gl as gl
        import pyglet.window

        width, height = self.size
        window = pyglet.window.Window(
            width, height, caption=self.title, resizable=False, vsync=False, visible=True
        )

        def on_close() -> bool:
            with self._lock:
                self._closed_by_user = True
                self._lock.notify_all()
            if self._on_close is not None:
                self._on_close()
            return True

        def on_key_press(symbol: int, modifiers: int) -> bool:
            if symbol == pyglet.window.key.ESCAPE:
                on_close()
            return True

        window.push_handlers(on_close=on_close, on_key_press=on_key_press)
        texture = pyglet.image.Texture.create(width, height, internalformat=gl.GL_RGB8)
        texture.min_filter = gl.GL_NEAREST
        texture.mag_filter = gl.GL_NEAREST
        self.window_id = int(getattr(window, "_window", 0) or 0)
        window.switch_to()
        gl.glClearColor(0.0, 0.0, 0.0, 1.0)
        window.clear()
        window.flip()
        return window, texture, gl

    def _loop(self, window: Any, texture: Any, gl: Any) -> None:
        while True:
            with self._lock:
                self._lock.wait_for(lambda: self._stop or self._pending is not None, timeout=0.02)
                if self._stop or self._closed_by_user:
                    return
                item, number = self._pending, self._offered
                self._pending = None
            window.switch_to()
            window.dispatch_events()
            if item is None:
                continue
            started = time.monotonic()
            self._show(window, texture, gl, self._picture(*item))
            with self._lock:
                self._shown = number
                self._lock.notify_all()
                # at most MAX_FPS draws a second: the CPU it leaves is the tracker's
                rest = started + 1 / MAX_FPS - time.monotonic()
                if rest > 0:
                    self._lock.wait_for(lambda: self._stop, timeout=rest)

    def _picture(self, frame: Frame, measurement: Any) -> Frame:
        """The RGB image shown: the overlay and the status line, fitted to the window."""
        drawn = draw_measurement(frame, measurement)
        width, height = self.size
        if drawn.shape[1] != width or drawn.shape[0] != height:
            drawn = np.asarray(
                cv2.resize(drawn, (width, height), interpolation=cv2.INTER_AREA), dtype=np.uint8
            )
        unit = max(1, round(min(width, height) / 240))
        text = preview_label(self.fps, measurement)
        origin = (4, height - 6 * unit)
        colour = (60, 220, 60) if getattr(measurement, "tracked", False) else (40, 40, 230)
        font, scale = cv2.FONT_HERSHEY_SIMPLEX, 0.4 * unit
        for dx in (-unit, 0, unit):  # a dark outline of the same strokes (a thicker line is
            for dy in (-unit, 0, unit):  # a wider font in OpenCV 5: it would not line up)
                at = (origin[0] + dx, origin[1] + dy)
                cv2.putText(drawn, text, at, font, scale, (0, 0, 0), unit)
        cv2.putText(drawn, text, origin, font, scale, colour, unit)
        return np.ascontiguousarray(drawn[..., ::-1])

    def _show(self, window: Any, texture: Any, gl: Any, rgb: Frame) -> None:
        import pyglet

        width, height = self.size
        # rows come top first; a negative pitch tells pyglet so (GL's rows go bottom-up)
        image = pyglet.image.ImageData(width, height, "RGB", rgb.tobytes(), pitch=-width * 3)
        texture.blit_into(image, 0, 0, 0)
        window.clear()
        texture.blit(0, 0, width=width, height=height)
        gl.glFinish()
        window.flip()


def _import_pyglet() -> Any:
    """pyglet with no hidden GLX context made at import (it stays off this thread)."""
    import pyglet

    pyglet.options["shadow_window"] = False
    pyglet.options["vsync"] = False
    return pyglet


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__
