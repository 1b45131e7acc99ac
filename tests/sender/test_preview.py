"""sender.preview: the ``send --preview`` window, read back from the X server (Xvfb).

The suite runs under ``xvfb-run``; without a display these tests are skipped (the
no-display error is tested on its own).
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from inkface.receiver.window import screenshot
from inkface.sender.preview import PreviewError, PreviewWindow, preview_label
from inkface.sender.tracker import Features, Measurement

needs_display = pytest.mark.skipif(not os.environ.get("DISPLAY"), reason="no X display")

SIZE = (320, 240)


def _measurement(tracked: bool = True) -> Measurement:
    p = np.array
    features = Features(
        pupil_left=p([200.0, 100.0]),
        pupil_right=p([120.0, 100.0]),
        eyelid_left_top=p([200.0, 90.0]),
        eyelid_left_bottom=p([200.0, 110.0]),
        eyelid_right_top=p([120.0, 90.0]),
        eyelid_right_bottom=p([120.0, 110.0]),
        brow_left=p([200.0, 70.0]),
        brow_right=p([120.0, 70.0]),
        mouth_left=p([195.0, 180.0]),
        mouth_right=p([125.0, 180.0]),
        lip_upper=p([160.0, 170.0]),
        lip_lower=p([160.0, 192.0]),
    )
    polygon = p([[125.0, 180.0], [160.0, 168.0], [195.0, 180.0], [160.0, 194.0]])
    nan = np.full(10, np.nan)
    return Measurement(
        tracked=tracked,
        parameters=nan,
        raw_parameters=nan,
        features=features if tracked else None,
        eyes_closed=(False, False),
        state="tracking" if tracked else "searching",
        mouth_polygon=polygon if tracked else None,
    )


def _near(pixels: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 40) -> np.ndarray:
    return (np.abs(pixels.astype(int) - rgb) <= tolerance).all(axis=-1)


@needs_display
def test_the_window_shows_the_overlay_colours() -> None:
    frame = np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)  # grey BGR
    with PreviewWindow(SIZE) as window:
        window.offer(frame, _measurement())
        assert window.flush(10.0)
        time.sleep(0.2)  # the X server has the swapped image
        shot = screenshot(window.window_id, SIZE)
    assert shot.shape == (SIZE[1], SIZE[0], 3)
    assert np.abs(shot[30:60, 5:60].astype(int) - 90).max() <= 2  # the camera image
    pupils = shot[90:111, 110:211]
    assert _near(pupils, (60, 220, 60)).sum() > 20  # green pupil crosses
    mouth = shot[160:200, 115:205]
    assert _near(mouth, (230, 40, 40)).sum() > 20  # the red lip polygon
    assert _near(mouth, (255, 230, 0)).sum() > 20  # yellow corners and lip mid points
    brows = shot[64:77, 100:220]
    assert _near(brows, (220, 60, 220)).sum() > 10  # magenta brows
    status = shot[SIZE[1] - 24 :, : SIZE[0] // 2]
    assert _near(status, (60, 220, 60), 30).sum() > 10  # "fps | tracking ok" in green


@needs_display
def test_no_face_is_shown_in_red_and_offer_never_waits() -> None:
    frame = np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)
    with PreviewWindow(SIZE) as window:
        start = time.perf_counter()
        for _ in range(200):
            window.offer(frame, _measurement(tracked=False))
        per_offer = (time.perf_counter() - start) / 200
        assert window.flush(10.0)
        time.sleep(0.2)
        shot = screenshot(window.window_id, SIZE)
        shown = window.frames_shown
    assert per_offer < 0.002, per_offer  # a mailbox: the tracker never waits on drawing
    assert shown == 200  # the newest frame is on screen (most were replaced unshown)
    status = shot[SIZE[1] - 24 :, : SIZE[0] // 2]
    assert _near(status, (230, 40, 40), 30).sum() > 10  # "tracking no face" in red
    assert not _near(shot, (60, 220, 60), 30).any()


def test_label_and_no_display(monkeypatch: pytest.MonkeyPatch) -> None:
    assert preview_label(29.96, _measurement()) == "30.0 fps | tracking ok"
    assert preview_label(0.0, _measurement(False)) == " 0.0 fps | tracking no face"
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(PreviewError, match="--preview needs a display"):
        PreviewWindow(SIZE)


@needs_display
def test_send_preview_runs_the_sender_and_closes(tmp_path: Path, shared_data: Path) -> None:
    """``SenderDaemon(preview=True)`` on a real clip: the window shows tracked frames."""
    import trackhelpers

    from inkface.sender.daemon import SenderConfig, SenderDaemon

    config = SenderConfig(
        source=str(trackhelpers.clip_path(shared_data)), to=("127.0.0.1", 9), max_frames=40
    )
    daemon = SenderDaemon(config, preview=True)
    assert daemon.preview is not None
    shots: list[Any] = []

    def watch() -> None:
        preview = daemon.preview
        while preview is not None and preview.frames_shown < 20:
            time.sleep(0.05)
        if preview is not None:
            shots.append(screenshot(preview.window_id, preview.size))

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    stats = daemon.run()
    watcher.join(timeout=10)
    assert stats.tracked > 10
    assert shots, "the preview showed fewer than 20 frames"
    assert _near(shots[0], (60, 220, 60), 30).sum() > 10  # pupils and the status in green
