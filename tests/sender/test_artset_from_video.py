"""`inkface artset from-video`: an art set built from a real video of a face."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from receiver.artset import load_artset, validate_artset
from receiver.cli import main
from receiver.reference import render_reference
from sender.artset_from_video import FromVideoError, build_from_video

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
