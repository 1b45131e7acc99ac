"""The built-in sample face video: deterministic, shaded, and it does what the demo needs."""

from __future__ import annotations

import io
import logging
import os
import time
from pathlib import Path

import numpy as np
import pytest

from inkface import sample_video
from inkface.protocol import PARAMETERS
from inkface.sender.capture import open_source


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
    from inkface.sender.tracker import FaceTracker, TrackerConfig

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


def test_progress_is_told_of_every_frame_and_the_file_appears_only_at_the_end(
    tmp_path: Path,
) -> None:
    target = tmp_path / "s.mp4"
    calls: list[tuple[int, int, bool]] = []
    sample_video.write_sample_video(
        target, seconds=0.3, progress=lambda d, t: calls.append((d, t, target.exists()))
    )
    assert [(d, t) for d, t, _ in calls] == [(d, 9) for d in range(10)]
    assert not any(exists for *_, exists in calls[:-1]) and calls[-1][2]  # renamed into place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.mp4"]


def test_an_interrupted_render_leaves_nothing_behind(tmp_path: Path) -> None:
    def interrupt(done: int, total: int) -> None:
        if done == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sample_video.write_sample_video(tmp_path / "s.mp4", seconds=0.5, progress=interrupt)
    assert list(tmp_path.iterdir()) == []


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_line_updates_one_line_on_a_terminal() -> None:
    out = _Terminal()
    show = sample_video.ProgressLine("rendering", out)
    for done in range(201):
        show(done, 200)
    text = out.getvalue()
    assert text.count("\n") == 1 and text.endswith("rendering: 100 % (200/200 frames)\n")
    assert text.count("\r") == 101  # once per percent, not once per frame


def test_progress_line_writes_a_few_plain_lines_to_a_file() -> None:
    out = io.StringIO()
    show = sample_video.ProgressLine("rendering", out)
    for done in range(271):
        show(done, 270)
    assert out.getvalue().splitlines() == [f"rendering: {p} %" for p in (0, 25, 50, 75, 100)]


def test_a_library_render_is_quiet_but_logs_quarters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO, logger="inkface.sample_video"):
        sample_video.write_sample_video(tmp_path / "s.mp4", seconds=0.2)
    assert capsys.readouterr() == ("", "")
    assert [r.getMessage().rsplit(" ", 2)[-2] for r in caplog.records] == [
        "0",
        "25",
        "50",
        "75",
        "100",
    ]


def test_first_use_reports_progress_and_clears_a_killed_render(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    name = f"inkface-sample-v{sample_video.VERSION}.mp4"
    stale, fresh = tmp_path / f"{name}.old.tmp.mp4", tmp_path / f"{name}.live.tmp.mp4"
    stale.write_bytes(b"half a video")
    fresh.write_bytes(b"another process is writing this one")
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    original = sample_video.write_sample_video
    monkeypatch.setattr(
        sample_video,
        "write_sample_video",
        lambda path, **kw: original(path, seconds=0.2, **kw),
    )
    calls: list[tuple[int, int]] = []
    path = sample_video.sample_video_path(tmp_path, progress=lambda d, t: calls.append((d, t)))
    assert path.is_file() and calls[-1] == (6, 6)
    assert not stale.exists() and fresh.exists()
