"""What users get wrong with track, bench tracker and the address syntax (issue S).

Each case goes through the real front door with real files made here; each must give one
line ``inkface: error: ...`` naming what and where, exit 2, and write no output.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from inkface import cli
from inkface._addr import host_port, peer
from inkface.commands import bridge as cmd_bridge
from inkface.sender.capture import open_source


def _fails(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("inkface: error: "), err
    return lines[0].removeprefix("inkface: error: ")


def _video(path: Path, frames: int, size: tuple[int, int] = (64, 48)) -> Path:
    """An MJPG AVI of noise (no face)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, size)
    rng = np.random.default_rng(0)
    for _ in range(frames):
        writer.write(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    writer.release()
    return path


def test_corrupt_video_is_one_clean_line(tmp_path: Path) -> None:
    # was: "[Errno 1094995529] Invalid data found ...: 'x.mp4'" plus FFmpeg/OpenCV noise lines
    bad = tmp_path / "corrupt.mp4"
    bad.write_bytes(np.random.default_rng(1).bytes(20000))
    argv = ["track", str(bad), "-o", "x.ifp"]
    code = f"from inkface.cli import main; raise SystemExit(main({argv!r}))"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert done.stderr == (
        f"inkface: error: cannot read video {bad}: Invalid data found when processing input\n"
    )
    assert not (tmp_path / "x.ifp").exists()


def test_empty_video_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "e.mp4").write_bytes(b"")
    line = _fails(capsys, ["track", str(tmp_path / "e.mp4"), "-o", str(tmp_path / "x.ifp")])
    assert line == f"cannot read video {tmp_path / 'e.mp4'}: the file is empty"


def test_video_truncated_half_way_ends_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # a video that becomes unreadable half-way: the frames before it, and one warning
    data = _video(tmp_path / "whole.avi", 40).read_bytes()
    half = tmp_path / "half.avi"
    half.write_bytes(data[: len(data) // 2])
    with caplog.at_level(logging.WARNING, "inkface.sender.capture"), open_source(half) as source:
        frames = sum(1 for _ in source)
    assert 5 < frames < 40
    assert [r.getMessage() for r in caplog.records] == [
        f"video file {half} ended after {frames} of about 40 frames (truncated or unreadable); "
        "using the frames read"
    ]


def test_profile_that_is_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # was: "inkface: error: Is a directory: x"
    video = _video(tmp_path / "v.avi", 3)
    argv = ["track", str(video), "-o", str(tmp_path / "x.ifp"), "--profile", str(tmp_path)]
    assert _fails(capsys, argv) == f"profile {tmp_path} is a folder, not a file"


@pytest.mark.parametrize(
    ("words", "message"),
    [
        (["--fps", "0"], "--fps is 0, it must be 1..1000"),
        (["--fps", "0.5"], "--fps is 0.5, it must be 1..1000"),  # a recording holds 1..1000
        (["--max-frames", "-3"], "--max-frames is -3, it must be 0 (all) or more"),
        (["--measurements", "."], "cannot write measurements .: it is a folder"),
        (["-o", "nodir/x.ifp"], "cannot write recording nodir/x.ifp: folder nodir does not exist"),
    ],
)
def test_track_options_checked_first(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    words: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    video = _video(tmp_path / "v.avi", 3)
    assert _fails(capsys, ["track", str(video), "-o", "x.ifp", *words]) == message
    assert not (tmp_path / "x.ifp").exists()


def test_video_with_no_face(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    wall = tmp_path / "wall.avi"
    writer = cv2.VideoWriter(str(wall), cv2.VideoWriter_fourcc(*"MJPG"), 30, (160, 120))
    for i in range(200):
        frame = np.empty((120, 160, 3), np.uint8)
        frame[:] = np.linspace(0, 255, 160, dtype=np.uint8)[None, :, None]
        frame[..., 1] = i
        writer.write(frame)
    writer.release()
    line = _fails(capsys, ["track", str(wall), "-o", str(tmp_path / "x.ifp")])
    assert line == f"no face found in video file {wall} (200 frames)"
    assert not (tmp_path / "x.ifp").exists()


def test_image_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("no images")
    assert _fails(capsys, ["track", str(empty), "-o", str(tmp_path / "x.ifp")]).startswith(
        "no images ("
    )
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    cv2.imwrite(str(mixed / "a1.png"), np.zeros((40, 50, 3), np.uint8))
    cv2.imwrite(str(mixed / "a2.png"), np.zeros((30, 50, 3), np.uint8))
    line = _fails(capsys, ["track", str(mixed), "-o", str(tmp_path / "x.ifp")])
    second = mixed / "a2.png"
    assert line == f"image {second} is 50x30, but the first image of image folder {mixed} is 50x40"
    assert not (tmp_path / "x.ifp").exists()


def test_webcam_that_does_not_exist(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = _fails(capsys, ["track", "7", "-o", str(tmp_path / "x.ifp")])
    assert line == "cannot open webcam 7 (no such camera, or it is busy)"


class _FakeCapture:
    """cv2.VideoCapture's part that capture uses; records how it was opened."""

    opened: list[tuple[object, ...]] = []

    def __init__(self, *args: object) -> None:
        _FakeCapture.opened.append(args)
        self.released = False

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return not self.released

    def read(self) -> tuple[bool, np.ndarray]:
        return True, np.zeros((48, 64, 3), np.uint8)

    def get(self, prop: int) -> float:
        return 30.0 if prop == cv2.CAP_PROP_FPS else 0.0

    def release(self) -> None:
        self.released = True


def test_a_device_path_opens_that_camera(monkeypatch: pytest.MonkeyPatch) -> None:
    # was: "cannot read video /dev/video0: the file is empty" (a device's size is 0)
    from inkface.sender import capture

    _FakeCapture.opened = []
    monkeypatch.setattr(capture.cv2, "VideoCapture", _FakeCapture)
    with open_source("/dev/null") as source:  # a character device here, as /dev/video0 is
        assert source.description == "camera /dev/null" and source.frame_count is None
        assert source.size == (64, 48) and next(iter(source)).shape == (48, 64, 3)
    assert _FakeCapture.opened == [("/dev/null", cv2.CAP_V4L2)]


def test_a_device_that_is_no_camera(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    line = _fails(capsys, ["track", "/dev/null", "-o", str(tmp_path / "x.ifp")])
    assert line == "cannot open camera /dev/null (not a video capture device, or it is busy)"


def test_a_missing_camera_device_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    missing = next(f"/dev/video{n}" for n in range(90, 100) if not Path(f"/dev/video{n}").exists())
    line = _fails(capsys, ["send", missing, "--to", "127.0.0.1:9", "--frames", "1"])
    assert line == f"cannot open camera {missing}: no such device"
    line = _fails(capsys, ["track", missing, "-o", str(tmp_path / "x.ifp")])
    assert line == f"cannot open camera {missing}: no such device"
    assert not (tmp_path / "x.ifp").exists()


@pytest.mark.parametrize(
    ("words", "message"),
    [
        # was: a cv2.error traceback
        (["--resize", "0x0"], "--resize 0x0: each side must be 16..8192 pixels"),
        # was: SystemExit text printed as is
        (["--resize", "big"], "--resize wants WxH (e.g. 640x480), got 'big'"),
        # was: tracked 1 frame
        (["--max-frames", "-1"], "--max-frames is -1, it must be 0 (all) or more"),
        # was: silently ignored
        (["--reference-dir", "nodir"], "--reference-dir nodir does not exist"),
        (["--blinks", "."], "blink label file . is a folder, not a file"),
    ],
)
def test_bench_tracker_options(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    words: list[str],
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    video = _video(tmp_path / "v.avi", 3)
    argv = ["bench", "tracker", str(video), "--landmarks-dir", "", *words]
    assert _fails(capsys, argv) == message


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("127.0.0.1:5005", ("127.0.0.1", 5005)),
        ("localhost:0", ("localhost", 0)),
        ("[::1]:9", ("::1", 9)),
        ("[fe80::1%lo]:65535", ("fe80::1%lo", 65535)),
    ],
)
def test_one_address_parser(text: str, expected: tuple[str, int]) -> None:
    assert host_port(text) == expected
    assert peer(text) == expected


@pytest.mark.parametrize(
    "text", ["localhost:99999", ":5", "nowhere", "host:", "::1:5", "[]:5", "a:-1", "a:5x"]
)
def test_one_address_parser_refuses(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="is not HOST:PORT or \\[IPv6\\]:PORT"):
        host_port(text)


def test_bridge_uses_the_same_parser() -> None:
    # was: cmd_bridge.parse_address, a copy that differed from inkface._addr.host_port
    assert cmd_bridge.host_port is host_port
    assert not hasattr(cmd_bridge, "parse_address")


def test_overlay_error_names_the_overlay_not_its_temp_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: "inkface: error: No such file or directory: /proc/.o.0hxddlnj.mp4"
    from inkface.protocol import FileError
    from inkface.sender.overlay import OverlayWriter

    with pytest.raises(FileError, match=r"^cannot write overlay video /proc/o\.mp4: "):
        OverlayWriter("/proc/o.mp4", 30.0, (64, 48))
