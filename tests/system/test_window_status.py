"""The receiver window's status overlay (``s`` toggles it), read back from Xvfb."""

from __future__ import annotations

import ctypes
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from inkface.receiver.sinks import open_sink
from inkface.receiver.window import WindowSink, screenshot

pytestmark = pytest.mark.skipif(not os.environ.get("DISPLAY"), reason="no X display")

SIZE = (480, 240)
LINE = "frames 120 lost 3 | render 29.9 fps 4 ms | latency 41/55 ms | degraded no"


def _until(check: Callable[[], bool], timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if check():
            return True
        time.sleep(0.05)
    return check()


def _dark_box(shot: np.ndarray) -> np.ndarray:
    """Where the overlay's box is (dark, translucent over the white frame)."""
    return (shot[6:58, 4:140] < 100).all(axis=-1)


def _press_s(window_id: int) -> bool:
    """The ``s`` key through XTest, with the window focused; False without XTest."""
    try:
        x11, xtst = ctypes.CDLL("libX11.so.6"), ctypes.CDLL("libXtst.so.6")
    except OSError:
        return False
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    x11.XSetInputFocus.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_ulong]
    x11.XFlush.argtypes = x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    xtst.XTestFakeKeyEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
    dpy = x11.XOpenDisplay(None)
    try:
        x11.XSetInputFocus(dpy, window_id, 1, 0)  # RevertToPointerRoot, CurrentTime
        code = x11.XKeysymToKeycode(dpy, 0x73)  # XK_s
        xtst.XTestFakeKeyEvent(dpy, code, 1, 0)
        xtst.XTestFakeKeyEvent(dpy, code, 0, 0)
        x11.XFlush(dpy)
    finally:
        x11.XCloseDisplay(dpy)
    return True


def test_the_status_overlay_is_off_until_toggled_and_shows_the_line() -> None:
    white = np.full((SIZE[1], SIZE[0], 3), 255, np.uint8)
    with open_sink("window", SIZE, 30) as sink:
        assert isinstance(sink, WindowSink)
        sink.show_status(LINE)
        sink.write(white)
        assert sink.flush()
        time.sleep(0.2)
        assert (screenshot(sink.window_id, SIZE) == 255).all()  # off by default
        assert sink.toggle_status() is True
        assert _until(lambda: _dark_box(screenshot(sink.window_id, SIZE)).mean() > 0.6)
        shot = screenshot(sink.window_id, SIZE)
        box = shot[:70, :300]
        light = (box > 180).all(axis=-1)
        assert light.sum() > 100  # the text, light on dark
        rows = np.flatnonzero(light.any(axis=1))
        assert rows.max() - rows.min() > 40  # one field a row: four rows
        assert (shot[150:, :] == 255).all()  # the rest of the frame is untouched
        sink.show_status("frames 1")  # a new line redraws a shown overlay
        assert _until(lambda: _dark_box(screenshot(sink.window_id, SIZE))[20:].mean() < 0.1)
        assert sink.toggle_status() is False
        assert _until(lambda: (screenshot(sink.window_id, SIZE) == 255).all())


def test_the_s_key_toggles_the_overlay() -> None:
    white = np.full((SIZE[1], SIZE[0], 3), 255, np.uint8)
    with open_sink("window", SIZE, 30) as sink:
        assert isinstance(sink, WindowSink)
        sink.show_status(LINE)
        sink.write(white)
        assert sink.flush()
        time.sleep(0.2)
        if not _press_s(sink.window_id):
            pytest.skip("no XTest library")
        assert _until(lambda: sink.status_visible)
        assert _until(lambda: _dark_box(screenshot(sink.window_id, SIZE)).mean() > 0.6)


def test_the_receiver_hands_its_status_line_to_the_window(tmp_path: Path) -> None:
    """``ReceiverDaemon`` with the window sink: the overlay gets ``status_line`` text."""
    from inkface.protocol import NEUTRAL, Recording, quantise, write_recording
    from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon

    recording = tmp_path / "still.ifp"
    codes = np.repeat(quantise(NEUTRAL)[None, :], 60, axis=0)
    write_recording(recording, Recording(fps=30.0, codes=codes, tracked=np.ones(60, bool)))
    sink = WindowSink((320, 240), 30, status=True)
    config = ReceiverConfig(artset="ink", sink="window", path=recording, size=(320, 240))
    try:
        ReceiverDaemon(config, sink=sink).run()
        assert sink.status_visible
        assert sink.flush()
        text = sink.status_text  # what the overlay draws
    finally:
        sink.close()
    assert text.startswith("frames 60 lost 0 | render ") and "degraded no" in text
