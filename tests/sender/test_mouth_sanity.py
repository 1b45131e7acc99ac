"""Mouth sanity (issue 16): a mouth above the nostrils or outside the lower face is no
mouth, and a mouth that jumps is held at its last good place, then re-acquired."""

from __future__ import annotations

import numpy as np
import pytest

from inkface.sender import tracker as tracker_module
from inkface.sender.tracker import FaceTracker, TrackerConfig


def _mouth(dx: float = 0.0, dy: float = 0.0) -> tracker_module.MouthResult:
    """A resting mouth in face-frame coordinates (IPD from the pupils' midpoint)."""

    def p(x: float, y: float) -> np.ndarray:
        return np.array([x + dx, y + dy])

    return tracker_module.MouthResult(
        p(0.35, 1.1),
        p(-0.35, 1.1),
        p(0.0, 1.02),
        p(0.0, 1.2),
        np.zeros((4, 2)),
        p(0, 1.1),
        0.1,
        0.7,
    )


def test_a_mouth_above_the_nostrils_or_off_the_face_is_rejected() -> None:
    tracker = FaceTracker()
    assert tracker._on_lower_face(_mouth())
    assert not tracker._on_lower_face(_mouth(dy=-0.7))  # on the nose
    assert not tracker._on_lower_face(_mouth(dx=0.8))  # beside the face


@pytest.mark.parametrize(("shift", "jumped"), [(0.05, False), (0.25, False), (0.45, True)])
def test_a_jump_is_a_move_beyond_the_limit(shift: float, jumped: bool) -> None:
    tracker = FaceTracker(TrackerConfig(mouth_max_jump=0.3))

    class _LastMouth:
        mouth_local = _mouth()

    assert tracker._mouth_jumped(_LastMouth(), _mouth(dy=-shift)) is jumped  # type: ignore[arg-type]


def test_no_last_mouth_means_no_jump() -> None:
    class _NoMouth:
        mouth_local = None

    assert not FaceTracker()._mouth_jumped(_NoMouth(), _mouth(dy=-1.0))  # type: ignore[arg-type]
