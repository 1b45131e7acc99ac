"""`inkface artset from-video`: an art set built from a real video of a face."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from inkface.authoring.from_video import (
    FromVideoError,
    _most_neutral,
    _Sample,
    _spread,
    build_from_video,
)
from inkface.cli import main
from inkface.protocol import MOUTH_SLICE
from inkface.receiver.artset import load_artset, validate_artset
from inkface.receiver.reference import render_reference
from inkface.sender.tracker import Features

VIDEO = "video/liveportrait_d18.mp4"  # 216 frames, frontal: pursed lips, wide open, smiles


@pytest.fixture(scope="module")
def built(
    shared_data: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, dict[str, object]]:
    video = shared_data / VIDEO
    if not video.is_file():
        pytest.skip(f"{video} is missing")
    out = tmp_path_factory.mktemp("from-video") / "me"
    summary = build_from_video(video, out)
    return out, summary


def test_builds_a_valid_set(built: tuple[Path, dict[str, object]]) -> None:
    out, summary = built
    problems = validate_artset(out)
    assert problems == [], "\n".join(map(str, problems))
    artset = load_artset(out)
    assert artset.name == "me"
    assert len(artset.eyes.drawings) == 4
    assert len(artset.mouths.drawings) == 6
    assert artset.eyes.mapping.mode == "delaunay"
    assert artset.mouths.mapping.mode == "delaunay"
    assert summary["tracked"] == summary["frames"] == 216
    # the head is the neutral frame, and its own frame is among the picks (the spread starts there)
    assert summary["head"] in summary["mouths"]  # type: ignore[operator]


def test_picked_mouths_span_the_tracked_expressions(built: tuple[Path, dict[str, object]]) -> None:
    out, _ = built
    artset = load_artset(out)
    lower = artset.mouths.training_points[:, 2]
    width = artset.mouths.training_points[:, 0]
    assert lower.max() - lower.min() > 0.3  # from closed to the wide-open shout
    assert width.max() - width.min() > 0.2  # pursed lips to a smile


def _frontal() -> Features:
    """A still frontal face, pixels: pupils 100 px apart, the mouth 120 px below them."""
    p = {
        "pupil_left": (300, 200),
        "pupil_right": (200, 200),
        "eyelid_left_top": (300, 194),
        "eyelid_left_bottom": (300, 206),
        "eyelid_right_top": (200, 194),
        "eyelid_right_bottom": (200, 206),
        "brow_left": (300, 172),
        "brow_right": (200, 172),
        "mouth_left": (290, 320),
        "mouth_right": (210, 320),
        "lip_upper": (250, 310),
        "lip_lower": (250, 335),
    }
    return Features(**{name: np.array(xy, np.float64) for name, xy in p.items()})


def test_the_spread_takes_held_extremes_and_skips_glitches() -> None:
    # 200 frames of a resting mouth that drifts slowly, with expressions held a while:
    # pursed (40-59), wide open (100-139, a fifth of the video: 20+ MADs out), a smile
    # (160-169); and tracking glitches: a corner on the cheek for one frame (80), a
    # two-frame flicker (180, 181) wider than the smile and more open than the yawn
    t = np.arange(200)
    mouth = np.stack(
        [0.80 + 0.02 * np.sin(t / 9), 0.10 + 0.01 * np.cos(t / 7), 0.12 + 0.02 * np.sin(t / 11)],
        axis=1,
    )
    jitter = 0.002 * np.sin(t * 2.1)[:, None]
    mouth[40:60] = np.array([0.55, 0.15, 0.12]) + jitter[40:60]
    mouth[100:140] = np.array([0.82, 0.13, 0.62]) + jitter[100:140]
    mouth[160:170] = np.array([1.05, 0.02, 0.22]) + jitter[160:170]
    mouth[80] = [1.40, 0.10, 0.30]
    mouth[180:182] = [[1.30, -0.05, 0.80], [1.20, 0.30, 0.75]]
    face = _frontal()
    params = np.tile(np.array([0.5, 0.5, 0.0, 0.1, 0.1, 0.28, 0.28, 0, 0, 0]), (200, 1))
    params[:, MOUTH_SLICE] = mouth
    samples = [_Sample(int(i), params[i], face) for i in t]
    head = _most_neutral(samples)
    picks = {s.index for s in _spread(samples, head, MOUTH_SLICE, 6)}
    assert head.index in picks
    assert picks.isdisjoint({80, 180, 181})
    assert picks & set(range(40, 60)) and picks & set(range(160, 170))
    assert picks & set(range(100, 140))  # the widest-open frame the face held


def test_parts_show_the_face_through_the_head(built: tuple[Path, dict[str, object]]) -> None:
    out, _ = built
    artset = load_artset(out)
    head = artset.heads[0].image
    for region in (artset.layout.eyes, artset.layout.mouth):
        assert head[region.y + region.height // 2, region.x + region.width // 2, 3] == 0
        assert head[region.y - 3, region.x + region.width // 2, 3] == 255
    frame = render_reference(artset, np.full(10, np.nan), size=(320, 240))
    # a skin-coloured face over the white background: reddish, not white, in the middle
    middle = frame[100:140, 140:180, :3].astype(int)
    assert (middle[..., 0] - middle[..., 2]).mean() > 15


def test_explicit_frames_and_bad_frames(shared_data: Path, tmp_path: Path) -> None:
    video = shared_data / VIDEO
    if not video.is_file():
        pytest.skip(f"{video} is missing")
    summary = build_from_video(
        video,
        tmp_path / "mine",
        mouth_frames=[0, 95, 120],
        eye_frames=[0, 60, 100],
        head_frame=0,
        max_frames=130,
    )
    assert (
        summary["mouths"] == [0, 95, 120]
        and summary["eyes"] == [0, 60, 100]
        and summary["head"] == 0
    )
    assert [p for p in validate_artset(tmp_path / "mine") if p.severity == "error"] == []
    with pytest.raises(FromVideoError, match="500"):
        build_from_video(video, tmp_path / "bad", mouth_frames=[1, 2, 500], max_frames=130)
    assert (
        main(["artset", "from-video", str(video), "-o", str(tmp_path / "x"), "--eye-frames", "a,b"])
        == 2
    )
