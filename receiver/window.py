"""The ``window`` sink: a real window on the X display that shows the frames (pyglet).

The window lives on its own thread. GL contexts are current per thread, and libglvnd
refuses to make the renderer's EGL context current on a thread where pyglet's GLX
context is current, so pyglet never runs on the caller's thread: ``write(frame)`` puts
the frame in a one-slot mailbox (a newer frame replaces one not shown yet — a live
receiver never waits for the display) and the window thread uploads it to a texture,
draws it 1:1 and swaps. ``flush()`` waits until the newest frame is on screen.

Opening fails at once with a SinkError when there is no display (``DISPLAY`` unset, or
an X server that does not answer). Closing the window (the close button, Escape) makes
the next ``write`` raise ``SinkClosed``.

The status overlay: ``show_status(text)`` hands the window the receiver's status line
(``receiver.daemon.status_line``, once a second); the ``s`` key (or ``toggle_status()``)
shows or hides it, one `` | ``-separated field a row, in a dark box at the top left.

``window_id`` is the X11 window id, so a test can read the screen back (``XGetImage``)
and compare it with the frame.
"""

from __future__ import annotations

import contextlib
import os
import threading
from typing import Any, ClassVar

import numpy as np

from inkface.receiver.sinks import Frame, Sink, SinkClosed, SinkError

__all__ = ["WindowSink"]

_OPEN_TIMEOUT_S = 20.0


class WindowSink(Sink):
    """Shows frames in a window of exactly the frame size (not resizable)."""

    realtime: ClassVar[bool] = True

    def __init__(
        self, size: tuple[int, int], fps: float, title: str = "inkface", status: bool = False
    ) -> None:
        super().__init__(size, fps)
        self.description = "window"
        display = os.environ.get("DISPLAY")
        if not display:
            raise SinkError(
                "the window sink needs a display, and DISPLAY is not set "
                "(run under an X server or xvfb-run, or choose a file sink: "
                "out.mp4, a folder, -, null)"
            )
        self.title = title
        self.window_id = 0
        self._lock = threading.Condition()
        self._pending: Frame | None = None
        self._written = 0  # frames handed to the mailbox
        self._shown = 0  # number of the newest frame that is on screen
        self._stop = False
        self._user_closed = False
        self._status_text = ""
        self._status_visible = status
        self._redraw = False  # the overlay changed: draw the last frame again
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._main, name="inkface-window", daemon=True)
        self._thread.start()
        if not self._ready.wait(_OPEN_TIMEOUT_S):
            self._stop_thread()
            raise SinkError(
                f"the window did not open on display {display!r} within {_OPEN_TIMEOUT_S:g} s"
            )
        if self._error is not None:
            self._thread.join(timeout=5)
            if type(self._error).__name__ == "NoSuchDisplayException":
                raise SinkError(f"cannot open a window: no X server answers on display {display!r}")
            raise SinkError(
                f"cannot open a window on display {display!r}: {_one_line(self._error)}"
            )

    @property
    def frames_shown(self) -> int:
        """How many of the written frames have been the newest on screen so far."""
        with self._lock:
            return self._shown

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until the newest written frame is on screen; False on timeout/closed window."""
        with self._lock:
            return (
                self._lock.wait_for(
                    lambda: (
                        self._shown >= self._written or self._user_closed or self._error is not None
                    ),
                    timeout,
                )
                and self._shown >= self._written
            )

    # -- the status overlay --------------------------------------------------------------
    @property
    def status_visible(self) -> bool:
        with self._lock:
            return self._status_visible

    @property
    def status_text(self) -> str:
        """The status line the overlay shows (the last ``show_status``)."""
        with self._lock:
            return self._status_text

    def show_status(self, text: str) -> None:
        """The status line to show (shown while the overlay is on; the ``s`` key)."""
        with self._lock:
            if text != self._status_text:
                self._status_text = text
                self._redraw = self._redraw or self._status_visible
                self._lock.notify_all()

    def toggle_status(self) -> bool:
        """Show or hide the status overlay (what the ``s`` key does); the new state."""
        with self._lock:
            self._status_visible = not self._status_visible
            self._redraw = True
            self._lock.notify_all()
            return self._status_visible

    # -- Sink -------------------------------------------------------------------------
    def _write(self, rgb: Frame) -> None:
        with self._lock:
            # (close() still runs afterwards and ends the window thread)
            if self._user_closed:
                raise SinkClosed("the window was closed")
            if self._error is not None:
                raise SinkError(f"the window failed: {_one_line(self._error)}")
            self._pending = rgb.copy()  # the caller may reuse its buffer
            self._written += 1
            self._lock.notify_all()

    def _close(self) -> None:
        if self._error is None and not self._user_closed:
            self.flush(timeout=5.0)
        self._stop_thread()

    def _abort(self) -> None:
        self._stop_thread()

    def _stop_thread(self) -> None:
        with self._lock:
            self._stop = True
            self._lock.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=10)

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
        except BaseException as error:  # noqa: BLE001 - reported at the next write
            with self._lock:
                self._error = error
                self._lock.notify_all()
        finally:
            with contextlib.suppress(Exception):  # closing anyway
                window.close()

    def _open(self) -> tuple[Any, Any, Any]:
        import pyglet

        pyglet.options["shadow_window"] = False  # no hidden GLX context on import
        pyglet.options["vsync"] = False
        import pyglet.gl as gl
        import pyglet.window

        width, height = self.size
        window = pyglet.window.Window(
            width, height, caption=self.title, resizable=False, vsync=False, visible=True
        )
        sink = self

        def on_close() -> bool:
            with sink._lock:
                sink._user_closed = True
                sink._lock.notify_all()
            return True

        def on_key_press(symbol: int, modifiers: int) -> bool:
            if symbol == pyglet.window.key.ESCAPE:
                on_close()
            elif symbol == pyglet.window.key.S:
                sink.toggle_status()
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
        import pyglet

        width, height = self.size
        overlay = _StatusOverlay(height)
        number = 0
        while True:
            with self._lock:
                self._lock.wait_for(
                    lambda: self._stop or self._pending is not None or self._redraw, timeout=0.02
                )
                if self._stop:
                    return
                frame, redraw = self._pending, self._redraw
                if frame is not None:
                    number = self._written
                self._pending, self._redraw = None, False
                status = self._status_text if self._status_visible else None
            window.switch_to()
            window.dispatch_events()
            if frame is None and not redraw:
                continue
            if frame is not None:
                # Rows come top first; a negative pitch tells pyglet so (GL's rows go up).
                image = pyglet.image.ImageData(
                    width, height, "RGB", frame.tobytes(), pitch=-width * 3
                )
                texture.blit_into(image, 0, 0, 0)
            window.clear()
            texture.blit(0, 0, width=width, height=height)
            if status is not None:
                overlay.draw(status)
            gl.glFinish()
            window.flip()
            with self._lock:
                self._shown = number
                self._lock.notify_all()


class _StatusOverlay:
    """The status line drawn over the frame: a dark box, one light row per field."""

    FONT_SIZE = 9
    ROW = 14  # pixels
    PAD = 4

    def __init__(self, height: int) -> None:
        import pyglet

        self._height = height
        self._batch = pyglet.graphics.Batch()
        self._box = pyglet.shapes.Rectangle(0, 0, 1, 1, color=(16, 16, 16, 220), batch=self._batch)
        self._labels: list[Any] = []
        self._text: str | None = None

    def draw(self, text: str) -> None:
        import pyglet

        if text != self._text:
            self._text = text
            for label in self._labels:
                label.delete()
            rows = [row.strip() for row in text.split(" | ") if row.strip()] or ["(no status yet)"]
            top = self._height - self.PAD
            self._labels = [
                pyglet.text.Label(
                    row,
                    font_name="DejaVu Sans Mono",
                    font_size=self.FONT_SIZE,
                    x=self.PAD + 2,
                    y=top - (i + 1) * self.ROW + 3,
                    color=(235, 235, 235, 255),
                    batch=self._batch,
                )
                for i, row in enumerate(rows)
            ]
            width = max(label.content_width for label in self._labels) + 2 * self.PAD + 4
            self._box.x, self._box.y = self.PAD - 2, top - len(rows) * self.ROW - 2
            self._box.width, self._box.height = width, len(rows) * self.ROW + 4
        self._batch.draw()


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return text


def screenshot(window_id: int, size: tuple[int, int], display: str | None = None) -> np.ndarray:
    """Read a window's pixels back from the X server (XGetImage) as (H, W, 3) uint8 RGB.

    For tests: this is what the X server shows, not what pyglet or GL think they drew.
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("X11") or "libX11.so.6"
    xlib = ctypes.CDLL(name)
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    xlib.XGetImage.restype = ctypes.c_void_p
    xlib.XGetImage.argtypes = [
        ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_int,
        ctypes.c_uint, ctypes.c_uint, ctypes.c_ulong, ctypes.c_int,
    ]  # fmt: skip

    class XImage(ctypes.Structure):
        _fields_ = [
            ("width", ctypes.c_int), ("height", ctypes.c_int), ("xoffset", ctypes.c_int),
            ("format", ctypes.c_int), ("data", ctypes.POINTER(ctypes.c_ubyte)),
            ("byte_order", ctypes.c_int), ("bitmap_unit", ctypes.c_int),
            ("bitmap_bit_order", ctypes.c_int), ("bitmap_pad", ctypes.c_int),
            ("depth", ctypes.c_int), ("bytes_per_line", ctypes.c_int),
            ("bits_per_pixel", ctypes.c_int), ("red_mask", ctypes.c_ulong),
            ("green_mask", ctypes.c_ulong), ("blue_mask", ctypes.c_ulong),
            ("obdata", ctypes.c_void_p),
            ("create_image", ctypes.c_void_p),
            ("destroy_image", ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)),
        ]  # fmt: skip

    dpy = xlib.XOpenDisplay(display.encode() if display else None)
    if not dpy:
        which: str | None = display or os.environ.get("DISPLAY")
        raise SinkError(f"cannot open X display {which!r}")
    try:
        width, height = size
        z_pixmap, all_planes = 2, 0xFFFFFFFF
        pointer = xlib.XGetImage(dpy, window_id, 0, 0, width, height, all_planes, z_pixmap)
        if not pointer:
            raise SinkError(f"XGetImage failed for window {window_id:#x}")
        image = XImage.from_address(pointer)
        try:
            if image.bits_per_pixel != 32 or image.byte_order != 0:
                raise SinkError(
                    f"unsupported X image: {image.bits_per_pixel} bits per pixel, "
                    f"byte order {image.byte_order}"
                )
            raw = np.ctypeslib.as_array(
                image.data, shape=(image.height * image.bytes_per_line,)
            ).copy()
            pixels = raw.reshape(image.height, image.bytes_per_line)[:, : width * 4].reshape(
                height, width, 4
            )
            shifts = [
                int(mask).bit_length() - 8
                for mask in (image.red_mask, image.green_mask, image.blue_mask)
            ]
            words = pixels.view("<u4")[..., 0]
            rgb = np.stack([(words >> shift) & 0xFF for shift in shifts], axis=-1).astype(np.uint8)
        finally:
            image.destroy_image(pointer)
        return rgb
    finally:
        xlib.XCloseDisplay(dpy)
