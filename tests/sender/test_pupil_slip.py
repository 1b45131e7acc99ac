"""Slipped pupils (issue 16): a matched pair whose roll jumps from last frame's is a slip,
unless it restores the roll of a recent pair both seen (a pupil that slipped onto a
glasses rim, or was held, coming back) or both pupils look like eyes in a fast roll."""

from __future__ import annotations

from collections import deque
from types import SimpleNamespace
from typing import Any

import numpy as np

from inkface.sender._track_eyes import EyeResult
from inkface.sender._track_util import FaceAxes
from inkface.sender.tracker import FaceTracker

IPD = 60.0
RIGHT = np.array([170.0, 150.0])


def _eye(pupil: np.ndarray, score: float = 0.9) -> EyeResult:
    zero = np.zeros(2)
    return EyeResult(pupil, True, score, 1.0, 10.0, zero, zero, 0.2, zero, 0.9)


def _left_at(roll: float) -> np.ndarray:
    """The left pupil of a pair with this roll (counter-clockwise as seen) and IPD."""
    return RIGHT + IPD * np.array([np.cos(roll), -np.sin(roll)])


def _face(last_roll: float, history: list[float]) -> Any:
    """What ``_drop_slipped`` reads of a tracked face: last frame's pupils at
    ``last_roll``, the recent pairs both seen at the rolls ``history``."""
    eye = SimpleNamespace(score_ref=0.9)
    return SimpleNamespace(
        scale=IPD,
        pupil_right=RIGHT.copy(),
        pupil_left=_left_at(last_roll),
        rolls=deque(history),
        eye_left=eye,
        eye_right=eye,
    )


def _kept(face: Any, roll: float, score: float = 0.6) -> tuple[bool, bool]:
    tracker = FaceTracker()
    predicted = FaceAxes.from_pupils(face.pupil_right, face.pupil_left)
    left, right = tracker._drop_slipped(
        face, predicted, _eye(_left_at(roll), score), _eye(RIGHT.copy(), score)
    )
    return left.found, right.found


def test_a_roll_jump_from_last_frame_is_a_slip_of_the_eye_that_moved() -> None:
    assert _kept(_face(0.0, [0.0] * 8), 0.2) == (False, True)
    assert _kept(_face(0.0, [0.0] * 8), 0.05) == (True, True)


def test_a_pupil_that_comes_back_to_the_earlier_roll_is_kept() -> None:
    # last frame's pair was left rolled by a pupil held on a rim (0.17); the earlier
    # pairs both seen were at about 0.05, and this frame's pair restores that roll
    face = _face(0.17, [0.05, 0.06, 0.07, 0.17])
    assert _kept(face, 0.03) == (True, True)
    assert _kept(face, -0.2) == (False, True)  # far from every recent roll: a slip


def test_a_fast_roll_with_both_eyes_well_matched_is_no_slip() -> None:
    face = _face(0.04, [0.04] * 8)
    assert _kept(face, -0.12, score=0.88) == (True, True)  # a laugh's head shake
    assert _kept(face, -0.12, score=0.6) == (False, True)  # a poor match: a slip
    assert _kept(face, 0.4, score=0.88) == (False, True)  # beyond max_roll_jump
