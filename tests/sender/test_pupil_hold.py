"""Pupils that stay on the eyes when the head moves fast (issue 16): ``FaceMotion``
(sender/_track_eyes.py) moves last frame's pupils with the upper face before the eyes are
searched (``TrackerConfig.predict_motion``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from inkface.sender._track_eyes import FaceMotion
from inkface.sender._track_util import FaceAxes
from inkface.sender.tracker import FaceTracker, TrackerConfig
from tests.sender.trackhelpers import clip_path, read_frames, reference_landmarks

IPD = 60.0
RIGHT, LEFT = np.array([170.0, 150.0]), np.array([230.0, 150.0])  # pupils, frame px


def _textured(shift: tuple[float, float] = (0.0, 0.0)) -> npt.NDArray[np.uint8]:
    """A 400x300 picture of smooth random texture (a stand-in for brows, skin and
    glasses), moved by ``shift`` pixels."""
    rng = np.random.default_rng(3)
    noise = rng.uniform(0, 255, (300, 400)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 4.0)
    smooth = cv2.normalize(smooth, None, 0, 255, cv2.NORM_MINMAX)
    moved = cv2.warpAffine(
        smooth,
        np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]),
        (400, 300),
        borderMode=cv2.BORDER_REFLECT,
    )
    return np.asarray(cv2.cvtColor(moved.astype(np.uint8), cv2.COLOR_GRAY2BGR))


def _follow(second: npt.NDArray[np.uint8]) -> npt.NDArray[np.float64]:
    motion = FaceMotion()
    axes = FaceAxes.from_pupils(RIGHT, LEFT)
    first = motion.follow(_textured(), RIGHT, LEFT, axes)
    assert np.allclose(first, 0.0)  # nothing to compare with yet
    return motion.follow(second, RIGHT, LEFT, axes)


def test_a_fast_move_of_the_face_is_followed() -> None:
    shift = _follow(_textured((0.6 * IPD, -0.2 * IPD)))
    assert np.hypot(*(shift - [0.6 * IPD, -0.2 * IPD])) < 0.05 * IPD


def test_a_still_face_or_a_small_move_is_left_to_the_pupil_search() -> None:
    assert np.allclose(_follow(_textured()), 0.0)
    assert np.allclose(_follow(_textured((0.05 * IPD, 0.0))), 0.0)


def test_a_face_that_cannot_be_found_predicts_no_motion() -> None:
    blank = np.full((300, 400, 3), 128, np.uint8)
    assert np.allclose(_follow(blank), 0.0)


def _jumped(frames: list[npt.NDArray[np.uint8]], at: int, dx: float) -> list[npt.NDArray[np.uint8]]:
    """The frames from ``at`` on moved ``dx`` pixels to the right (a head jerk)."""
    out = []
    for i, frame in enumerate(frames):
        if i >= at:
            h, w = frame.shape[:2]
            move = np.float32([[1, 0, dx], [0, 1, 0]])
            frame = cv2.warpAffine(frame, move, (w, h), borderMode=cv2.BORDER_REPLICATE)
        out.append(frame)
    return out


def _pupil_errors(config: TrackerConfig, shared_data: Path) -> npt.NDArray[np.float64]:
    frames = read_frames(clip_path(shared_data), 40)
    points = reference_landmarks(shared_data)[: len(frames)]
    ipd = float(np.median(np.hypot(*(points[:, 67] - points[:, 66]).T)))
    dx, at = 0.6 * ipd, 25
    tracker = FaceTracker(config)
    errors = []
    for i, frame in enumerate(_jumped(frames, at, dx)):
        m = tracker.update(frame)
        if i > at and m.tracked and m.features is not None:
            truth = points[i, [66, 67]] + [dx, 0.0]
            found = np.array([m.features.pupil_right, m.features.pupil_left])
            errors.append(float(np.hypot(*(found - truth).T).max()) / ipd)
    return np.array(errors)


def test_pupils_stay_on_the_eyes_through_a_head_jerk(shared_data: Path) -> None:
    errors = _pupil_errors(TrackerConfig(), shared_data)
    assert len(errors) >= 10
    assert np.median(errors) < 0.1


def test_predict_motion_can_be_switched_off() -> None:
    assert TrackerConfig().predict_motion is True
    assert TrackerConfig(predict_motion=False).predict_motion is False
