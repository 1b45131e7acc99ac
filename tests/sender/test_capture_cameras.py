"""sender.capture's cameras: ``--list-cameras`` (a fake /dev and sysfs through the seams,
and for real: ``none`` on a machine with no camera), ``--camera-size``/``--camera-fps``,
``/dev/videoN`` and ``video=NAME``."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from inkface.sender import capture
from inkface.sender.capture import (
    CameraInfo,
    CameraMode,
    CameraSettings,
    SourceError,
    camera_lines,
    capture_report,
    list_cameras,
    open_source,
    parse_camera_size,
)

LINE = re.compile(r"(\d+)\t([^\t]+)\t([^\t]+)\t((?:\d+x\d+@[0-9.]+)(?: \d+x\d+@[0-9.]+)*|-)")
"""The documented ``--list-cameras`` line: INDEX, PATH, NAME, MODES (tab-separated)."""


def _fake_tree(tmp_path: Path) -> tuple[Path, Path]:
    dev, sysfs = tmp_path / "dev", tmp_path / "sys"
    dev.mkdir()
    for n, name in ((0, "Integrated Camera: Integrated C\n"), (1, "Integrated Camera\n"),
                    (10, "USB\tCam  HD\n"), (2, None)):  # fmt: skip
        (dev / f"video{n}").touch()
        if name is not None:
            (sysfs / f"video{n}").mkdir(parents=True)
            (sysfs / f"video{n}" / "name").write_text(name)
    (dev / "videofoo").touch()  # not a node name
    return dev, sysfs


def test_list_cameras_linux_from_a_fake_tree(tmp_path: Path) -> None:
    dev, sysfs = _fake_tree(tmp_path)
    asked: list[object] = []

    def probe(device: str | int) -> tuple[CameraMode, ...] | None:
        asked.append(device)
        if str(device).endswith("video1"):
            return None  # a UVC metadata node: does not capture
        return (CameraMode(640, 480, 30.0), CameraMode(1280, 720, 7.5))

    cameras = list_cameras(platform="linux", dev=dev, sysfs=sysfs, probe=probe)
    assert asked == [str(dev / f"video{n}") for n in (0, 1, 2, 10)]  # numeric order
    assert [(c.index, c.name) for c in cameras] == [
        (0, "Integrated Camera: Integrated C"),
        (2, "camera 2"),  # no sysfs name
        (10, "USB Cam HD"),  # whitespace folded: the line stays tab-separated
    ]
    lines = camera_lines(cameras)
    assert lines[0] == f"0\t{dev}/video0\tIntegrated Camera: Integrated C\t640x480@30 1280x720@7.5"
    assert all(LINE.fullmatch(line) for line in lines), lines


def test_list_cameras_elsewhere_tries_opencv_indices() -> None:
    def probe(device: str | int) -> tuple[CameraMode, ...] | None:
        return (CameraMode(1920, 1080, 0.0),) if device in (0, 3) else None

    cameras = list_cameras(platform="win32", probe=probe, max_index=5)
    assert camera_lines(cameras) == ["0\t-\tcamera 0\t1920x1080@0", "3\t-\tcamera 3\t1920x1080@0"]
    assert camera_lines([CameraInfo(1, "x", "-", ())]) == ["1\t-\tx\t-"]


def test_no_cameras_is_none() -> None:
    assert camera_lines([]) == ["none"]
    assert list_cameras(platform="linux", dev=Path("/nonexistent-dev")) == []


def test_send_list_cameras_for_real() -> None:
    """This machine has no /dev/video*: the command says ``none`` and exits 0."""
    if list(Path("/dev").glob("video*")):
        pytest.skip("this machine has cameras")
    done = subprocess.run(
        [sys.executable, "-m", "inkface.cli", "send", "--list-cameras"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (done.returncode, done.stdout) == (0, "none\n"), done.stderr


def test_camera_size_and_fps_parse_and_check() -> None:
    assert parse_camera_size("1280x720") == (1280, 720)
    assert parse_camera_size(" 640X480 ") == (640, 480)
    for bad in ("1280", "x720", "1280x", "-1x5", "12.5x3"):
        with pytest.raises(SourceError, match="--camera-size"):
            parse_camera_size(bad)
    with pytest.raises(SourceError, match="--camera-size 0x480"):
        CameraSettings(size=(0, 480))
    with pytest.raises(SourceError, match="--camera-fps 0"):
        CameraSettings(fps=0)


class _FakeCapture:
    """cv2.VideoCapture's surface: it rounds what it is asked for, as cameras do."""

    def __init__(self) -> None:
        self.props = {cv2.CAP_PROP_FRAME_WIDTH: 640.0, cv2.CAP_PROP_FRAME_HEIGHT: 480.0,
                      cv2.CAP_PROP_FPS: 30.0, cv2.CAP_PROP_FRAME_COUNT: -1.0}  # fmt: skip
        self.asked: list[tuple[int, float]] = []

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return True

    def set(self, prop: int, value: float) -> bool:
        self.asked.append((prop, value))
        if prop == cv2.CAP_PROP_FPS:
            value = min(value, 24.0)
        elif prop == cv2.CAP_PROP_FRAME_WIDTH:
            value = min(value, 1280.0)
        elif prop == cv2.CAP_PROP_FRAME_HEIGHT:
            value = min(value, 720.0)
        self.props[prop] = value
        return True

    def get(self, prop: int) -> float:
        return self.props.get(prop, 0.0)

    def read(self) -> tuple[bool, np.ndarray]:
        width, height = (
            int(self.props[cv2.CAP_PROP_FRAME_WIDTH]),
            int(self.props[cv2.CAP_PROP_FRAME_HEIGHT]),
        )
        return True, np.zeros((height, width, 3), np.uint8)

    def grab(self) -> bool:
        return True

    def release(self) -> None:
        pass


def test_camera_settings_go_to_the_capture_and_the_report_says_what_it_gave(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    fake = _FakeCapture()
    monkeypatch.setattr(capture.cv2, "VideoCapture", lambda *a: fake)
    settings = CameraSettings(size=(1920, 1080), fps=60)
    with open_source(0, camera=settings) as source:
        assert source.live and source.frame_count is None
        assert source.size == (1280, 720) and source.fps == 24.0  # what it gave
        report = capture_report(source, settings)
    assert (cv2.CAP_PROP_FRAME_WIDTH, 1920.0) in fake.asked
    assert (cv2.CAP_PROP_FPS, 60.0) in fake.asked
    assert report == "webcam 0: asked for 1920x1080 at 60 fps, it gives 1280x720 at 24 fps"
    ok = CameraSettings(size=(1280, 720))
    assert capture_report(source, ok) == "webcam 0: asked for 1280x720, got 1280x720 at 24 fps"
    assert capture_report(source, None) is None


def test_probe_modes_reports_the_current_mode_then_what_it_accepts(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(capture.cv2, "VideoCapture", lambda *a: _FakeCapture())
    modes = capture.probe_modes("/dev/video0")
    assert [str(m) for m in modes or ()] == ["640x480@30", "320x240@30", "1280x720@30"]


def test_dev_video_path_is_a_camera_not_an_empty_file(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match=r"^cannot open camera /dev/video7: no such device$"):
        open_source("/dev/video7")
    null = Path("/dev/null")  # a character device that is no camera
    with pytest.raises(SourceError, match="not a video capture device"):
        open_source(null)


def test_video_equals_name_is_directshow_on_windows_only() -> None:
    with pytest.raises(SourceError, match="video=NAME names a DirectShow camera"):
        open_source("video=Integrated Camera", platform="linux")
    with pytest.raises(SourceError, match="give the camera's name"):
        open_source("video=", platform="win32")
