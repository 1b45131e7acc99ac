"""Helpers for the tracker tests (issue 6): short real clips from shared_data, made-up
videos. Imported by tests/sender/test_tracker*.py, test_capture.py, test_cmd_track.py;
fixtures are defined in those files (prefixed track_) so nothing here clashes with other
tests in this folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from inkface.sender.capture import open_source

CLIP = "liveportrait_d18.mp4"  # 480x480, frontal, plain background: the short real clip


def read_frames(path: Path, count: int) -> list[npt.NDArray[np.uint8]]:
    with open_source(path) as source:
        return [frame for _, frame in zip(range(count), source, strict=False)]


def clip_path(shared_data: Path) -> Path:
    path = shared_data / "video" / CLIP
    if not path.is_file():
        pytest.skip(f"{path} missing")
    return path


def reference_landmarks(shared_data: Path, stem: str = Path(CLIP).stem) -> npt.NDArray[np.float64]:
    path = shared_data / "reference_osf" / (stem + ".npz")
    if not path.is_file():
        pytest.skip(f"{path} missing")
    return np.load(path)["landmarks"].astype(np.float64)


def write_video(path: Path, frames: list[npt.NDArray[np.uint8]], fps: int = 25) -> Path:
    """Frames (BGR) -> an H.264 MP4 through PyAV."""
    import av

    height, width = frames[0].shape[:2]
    with av.open(str(path), mode="w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        for frame in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format="bgr24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


def no_face_video(folder: Path) -> Path:
    """A short video of a textured, colourful scene with no face in it."""
    rng = np.random.default_rng(1)
    ys, xs = np.mgrid[0:240, 0:320]
    frames = []
    for i in range(12):
        base = np.stack([(xs + 4 * i) % 256, (ys * 2) % 256, ((xs + ys) // 2) % 256], axis=-1)
        noise = rng.integers(0, 40, size=base.shape)
        frames.append(np.clip(base + noise, 0, 255).astype(np.uint8))
    return write_video(folder / "noface.mp4", frames)
