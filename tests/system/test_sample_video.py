"""The built-in sample face video: deterministic, shaded, and it does what the demo needs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from protocol import PARAMETERS
from sender import sample_video
from sender.capture import open_source


def test_frames_are_deterministic_and_shaded() -> None:
    a = sample_video.render_frame(40)
    b = sample_video.render_frame(40)
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    # not a flat cartoon: many distinct colours, and some noise everywhere
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 5000
    assert np.abs(np.diff(a.astype(int), axis=1)).mean() > 1.0


def test_truth_stays_in_range_and_shows_every_expression() -> None:
    t = np.arange(0, sample_video.SECONDS, 1 / sample_video.FPS)
    truth = np.array([sample_video.truth(x) for x in t])
    low = np.array([p.low for p in PARAMETERS])
    high = np.array([p.high for p in PARAMETERS])
    assert np.all(truth >= low) and np.all(truth <= high)
    lid = truth[:, 3]
    closed = np.flatnonzero(lid < 0.01)
    blinks = 1 + np.count_nonzero(np.diff(closed) > 3)
    assert blinks >= 5
    assert np.any(np.abs(truth[:, 3] - truth[:, 4]) > 0.08)  # a wink
    assert truth[:, 5].max() > truth[0, 5] + 0.1 and truth[:, 5].min() < truth[0, 5] - 0.05  # brows
    assert truth[:, 7].max() > 0.95 and truth[:, 7].min() < 0.6  # smile wide, "O" narrow
    assert truth[:, 9].max() > 0.35  # mouth wide open
    assert np.ptp(truth[:, 2]) > 0.15 and np.ptp(truth[:, 0]) > 0.05  # roll and motion


def test_video_file_is_written_atomically_and_decodes(tmp_path: Path) -> None:
    path = sample_video.write_sample_video(tmp_path / "s.mp4", seconds=0.5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.mp4"]
    with open_source(str(path)) as source:
        frames = list(source)
        assert source.fps == 30
    assert len(frames) == 15
    first = sample_video.render_frame(0).astype(int)
    assert np.abs(frames[0].astype(int) - first).mean() < 4  # H.264 at crf 18


def test_sample_path_is_cached(tmp_path: Path) -> None:
    calls = []
    original = sample_video.write_sample_video

    def fake(path: Path, *args: object, **kwargs: object) -> Path:
        calls.append(path)
        return original(path, seconds=0.2)

    sample_video.write_sample_video = fake  # type: ignore[assignment]
    try:
        first = sample_video.sample_video_path(tmp_path)
        second = sample_video.sample_video_path(tmp_path)
    finally:
        sample_video.write_sample_video = original
    assert first == second and first.is_file() and len(calls) == 1


def test_the_tracker_follows_the_sample_face(short_video: Path) -> None:
    """The demo's premise: the colour tracker reads the sample's own parameters back."""
    from sender.tracker import FaceTracker, TrackerConfig

    tracker = FaceTracker(TrackerConfig())
    got, truth = [], []
    with open_source(str(short_video)) as source:
        for index, frame in enumerate(source):
            m = tracker.update(frame)
            if m.tracked:
                got.append(m.parameters)
                truth.append(sample_video.truth(index / sample_video.FPS))
    assert len(got) >= 0.95 * 75
    error = np.median(np.abs(np.array(got) - np.array(truth)), axis=0)
    names = [p.name for p in PARAMETERS]
    limits = {
        "pupil_x": 0.01,
        "pupil_y": 0.02,
        "angle": 0.03,
        "eyelid_left": 0.04,
        "eyelid_right": 0.04,
        "brow_left": 0.05,
        "brow_right": 0.05,
        "mouth_width": 0.08,
        "lip_upper": 0.06,
        "lip_lower": 0.06,
    }
    for name, limit in limits.items():
        assert error[names.index(name)] < limit, (name, error[names.index(name)])
