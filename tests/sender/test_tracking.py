"""``inkface.tracking``: the one "track a video to parameters" loop (issue 15), and where
the benchmarks find the shared data (``inkface.shared_data``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import trackhelpers

from inkface.sender.capture import SourceError, open_source
from inkface.sender.profile import ProfileError
from inkface.sender.tracker import FaceTracker
from inkface.shared_data import SharedDataError, find_shared_data, shared_data_dir
from inkface.tracking import (
    TrackedFrame,
    calibrate_neutral,
    neutral_profile,
    open_tracking,
    track_video,
    tracker_fingerprint,
)


def _noise_video(path: Path, frames: int, size: tuple[int, int] = (64, 48)) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, size)
    rng = np.random.default_rng(0)
    for _ in range(frames):
        writer.write(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    writer.release()
    return path


def test_the_same_measurements_as_a_plain_tracker_loop(shared_data: Path) -> None:
    clip = trackhelpers.clip_path(shared_data)
    video = track_video(clip, max_frames=25)
    tracker = FaceTracker()
    with open_source(clip) as source:
        expected = [tracker.update(frame) for _, frame in zip(range(25), source, strict=False)]
    assert len(video) == 25 and video.fps == 30.0 and video.size == (480, 480)
    assert video.description == f"video file {clip}"
    assert np.array_equal(video.tracked, [m.tracked for m in expected])
    assert np.array_equal(video.parameters(), [m.parameters for m in expected], equal_nan=True)
    raw = [m.raw_parameters for m in expected]
    assert np.array_equal(video.raw_parameters(), raw, equal_nan=True)
    assert [f.index for f in video.frames] == list(range(25))
    assert video.frames[3].time_s == pytest.approx(3 / 30.0)
    assert all(ms > 0 for ms in video.update_ms)


def test_max_frames_resize_keep_and_progress(tmp_path: Path) -> None:
    path = _noise_video(tmp_path / "noise.avi", 12)
    seen: list[TrackedFrame] = []
    video = track_video(path, max_frames=5, resize=(32, 24), progress=seen.append)
    assert len(video) == 5 and video.size == (32, 24) and video.fps == 25.0
    assert [f.index for f in seen] == [0, 1, 2, 3, 4]
    assert all(f.image is not None and f.image.shape == (24, 32, 3) for f in seen)
    assert all(f.image is None for f in video.frames)  # not kept unless asked
    assert not video.tracked.any()  # noise: no face, NaN parameters
    assert video.parameters().shape == (5, 10) and np.isnan(video.parameters()).all()
    kept = track_video(path, keep_images=True)
    assert len(kept) == 12 and all(f.image is not None for f in kept.frames)
    assert kept.size == (64, 48)


def test_open_tracking_records_what_was_tracked_before_a_break(tmp_path: Path) -> None:
    path = _noise_video(tmp_path / "noise.avi", 10)
    with open_tracking(path) as tracking:
        assert (tracking.fps, tracking.size) == (25.0, (64, 48))
        for frame in tracking:
            if frame.index == 3:
                break
        assert len(tracking.result()) == 4


def test_a_missing_source_fails_before_tracking(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="source not found"):
        track_video(tmp_path / "nothing.mp4")


def test_tracker_fingerprint_is_stable() -> None:
    first = tracker_fingerprint()
    assert first == tracker_fingerprint()
    assert len(first) == 16 and int(first, 16) >= 0


def test_shared_data_only_where_told(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("INKFACE_SHARED_DATA", raising=False)
    assert find_shared_data() is None
    with pytest.raises(SharedDataError) as info:
        shared_data_dir(None, "inkface bench tracker")
    assert str(info.value) == (
        "inkface bench tracker: no shared data: pass --data-dir DIR or set INKFACE_SHARED_DATA"
    )
    assert shared_data_dir(tmp_path, "x") == tmp_path  # --data-dir
    with pytest.raises(SharedDataError, match=r"--data-dir .*nope is not a folder"):
        find_shared_data(tmp_path / "nope")
    monkeypatch.setenv("INKFACE_SHARED_DATA", str(tmp_path))
    assert find_shared_data() == tmp_path
    (tmp_path / "given").mkdir()
    assert find_shared_data(tmp_path / "given") == tmp_path / "given"  # the option wins
    monkeypatch.setenv("INKFACE_SHARED_DATA", str(tmp_path / "gone"))
    assert find_shared_data() is None
    with pytest.raises(SharedDataError, match="INKFACE_SHARED_DATA is .*gone, which is not a"):
        shared_data_dir(None, "inkface bench bandwidth")


def test_calibrate_neutral_takes_only_the_first_seconds(shared_data: Path) -> None:
    clip = trackhelpers.clip_path(shared_data)
    profile = calibrate_neutral(clip, 1.0)  # 30 frames at 30 fps
    assert 10 <= profile.frames <= 30
    assert "first 1 s" in profile.source
    video = track_video(clip, max_frames=30)
    again = neutral_profile(video, 1.0)
    np.testing.assert_allclose(again.neutral, profile.neutral)


def test_neutral_profile_needs_tracked_frames(tmp_path: Path) -> None:
    video = track_video(_noise_video(tmp_path / "noise.avi", 12))
    with pytest.raises(ProfileError):
        neutral_profile(video, 0.2)
