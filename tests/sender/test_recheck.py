"""The face re-check spread over frames (issue 16: no stall every ``verify_every``
frames): its pieces cover the detector's window sizes exactly once, and spreading it
changes nothing that the tracker reports."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import trackhelpers

from inkface.sender import _track_detect as detect
from inkface.sender.tracker import FaceTracker, TrackerConfig


@pytest.mark.parametrize("width", [30.0, 64.0, 100.0, 276.0, 600.0])
@pytest.mark.parametrize("parts", [1, 2, 3, 5, 9])
def test_the_pieces_cover_every_window_size_once(width: float, parts: int) -> None:
    region = detect.RecheckRegion.around(detect.FaceBox(50, 50, width, width), 1280, 720)
    levels = region.windows()
    pieces = detect.split_windows(region, parts)
    assert len(pieces) == min(parts, len(levels))
    covered = [w for low, high in pieces for w in levels if low <= w <= high]
    assert covered == levels  # each level once, smallest first


def test_the_pieces_together_find_what_one_pass_finds(shared_data: Path) -> None:
    frames = trackhelpers.read_frames(trackhelpers.clip_path(shared_data), 60)
    detector = detect.Detector(320, 60, (0.25, 0.6))
    for frame in frames[::20]:
        grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        box = detector.faces(grey)[0]
        region = detect.RecheckRegion.around(box, grey.shape[1], grey.shape[0])
        levels = region.windows()
        image = detect.recheck_image(frame, region)
        whole = detect.group_faces(detector.scan(image, region, (levels[0], levels[-1])))
        pieces = [
            found
            for windows in detect.split_windows(region, 5)
            for found in detector.scan(image, region, windows)
        ]
        spread = detect.group_faces(pieces)
        assert len(whole) == len(spread) == 1
        assert np.allclose(whole[0].centre, spread[0].centre) and whole[0].w == spread[0].w


def test_a_spread_recheck_reports_the_same_and_runs_on_five_frames(
    shared_data: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    frames = trackhelpers.read_frames(trackhelpers.clip_path(shared_data), 75)
    calls: list[int] = []  # the frame of each piece
    at = [0]
    original = detect.Detector.scan

    def spy(self: detect.Detector, *args: object) -> list[detect.FaceBox]:
        calls.append(at[0])
        return original(self, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(detect.Detector, "scan", spy)
    results = {}
    for parts in (1, 5):
        tracker = FaceTracker(TrackerConfig(verify_parts=parts))
        calls.clear()
        params = []
        for at[0], frame in enumerate(frames):
            params.append(np.nan_to_num(tracker.update(frame).parameters))
        results[parts] = (np.array(params), list(calls))
    assert np.array_equal(results[1][0], results[5][0])
    one, five = results[1][1], results[5][1]
    assert len(one) >= 2 and len(five) == 5 * len(one)  # every re-check in 5 pieces
    assert five[:5] == list(range(one[0], one[0] + 5))  # on consecutive frames


def test_verify_parts_must_be_at_least_one() -> None:
    with pytest.raises(ValueError, match="verify_parts"):
        TrackerConfig(verify_parts=0)
