"""The lower lip follows the jaw and stays off the chin (issue 16): a laugh drops the lower
lip far in one frame, under the open mouth's dark inside; below a closed mouth the chin's
lip-like colours (stubble, the fold's shadow, a reddish chin) are not taken for lip, nor
is a reddish chin below an open mouth, across the skin between them.

Made-up faces drawn at 4x and shrunk (``INTER_AREA``), a little noise. IPD 100 px; the
mouth's corners 0.35 IPD either side of the face's vertical, the line between the lips
(or the upper lip's lower edge) 1.1 IPD below the pupils."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from inkface.sender import _track_mouth as mouth
from inkface.sender._track_util import FaceAxes

Image = npt.NDArray[np.uint8]
SIZE = 320
IPD = 100.0
AXES = FaceAxes.from_pupils(np.array([110.0, 100.0]), np.array([210.0, 100.0]))
MOUTH_Y = 100.0 + 1.1 * IPD
HALF_WIDTH = 0.35 * IPD
LOWER_LIP = 0.13  # IPD
SKIN = (150, 170, 215)  # BGR
LIP = (120, 110, 195)
INSIDE = (35, 30, 55)  # the dark inside of an open mouth
# The chin's stubble or redness: toward the lips' hue, as light as the skin around it.
CHIN = 0.2 * np.array(SKIN, np.float64) + 0.8 * np.array(LIP, np.float64) * (
    np.mean(SKIN) / np.mean(LIP)
)
SUPER = 4


def draw(opening: float = 0.0, *, chin: float | None = None, seed: int = 0) -> Image:
    """A face with a mouth open ``opening`` IPD at its middle; ``chin`` (IPD below the
    lower lip's bottom, 0: touching it) paints a lip-like patch (``CHIN``) 0.45 IPD
    high and half the mouth wide there."""
    n = SIZE * SUPER
    ys, xs = (np.mgrid[0:n, 0:n].astype(np.float64) + 0.5) / SUPER
    image = np.empty((n, n, 3), np.float64)
    image[:] = SKIN
    x = (xs - 160.0) / HALF_WIDTH
    y = ys - MOUTH_Y
    profile = np.sqrt(np.clip(1.0 - x * x, 0.0, 1.0))
    across = np.abs(x) < 1.0
    gap = opening * IPD * profile
    bottom = gap + LOWER_LIP * IPD * profile
    image[(y <= 0) & (-y <= 0.1 * IPD * profile) & across] = LIP
    image[(y > gap) & (y <= bottom) & across] = LIP
    if opening > 0.0:
        image[(y > 0) & (y <= gap) & across] = INSIDE
    else:
        image[(np.abs(y) < 1.0) & across] = np.array(LIP, np.float64) * 0.45
    if chin is not None:
        top = (opening + LOWER_LIP + chin) * IPD
        patch = (np.abs(x) < 0.5) & (y > top) & (y < top + 0.45 * IPD)
        if chin == 0.0:
            patch &= y > bottom - 1.0
        image[patch] = CHIN
    small = cv2.resize(image, (SIZE, SIZE), interpolation=cv2.INTER_AREA)
    noise = np.random.default_rng(seed).normal(0.0, 2.0, small.shape)
    return np.clip(small + noise, 0, 255).astype(np.uint8)


def track(frames: list[Image]) -> list[mouth.MouthResult | None]:
    model = mouth.learn_mouth(draw(), AXES)
    assert model is not None, "no mouth learnt"
    return [mouth.track_mouth(f, AXES, model, 0.02, max_adapt_area=1.5) for f in frames]


def lower_lip_error(result: mouth.MouthResult | None, opening: float) -> float:
    """How far the lower lip's mid point is from the drawn one's bottom, IPD."""
    assert result is not None
    return abs(float(result.lip_lower[1]) - (MOUTH_Y + (opening + LOWER_LIP) * IPD)) / IPD


def test_the_lower_lip_drops_with_the_jaw_in_one_frame() -> None:
    """A laugh: closed, then open 0.3 IPD in the next frame; the lower lip is found there
    at once, not 0.1 IPD a frame (a search grown only a little from last frame's blob)."""
    frames = [draw(seed=k) for k in range(12)] + [draw(0.3, seed=50), draw(0.35, seed=51)]
    results = track(frames)
    assert lower_lip_error(results[11], 0.0) <= 0.05
    assert lower_lip_error(results[12], 0.3) <= 0.06
    assert lower_lip_error(results[13], 0.35) <= 0.06


def test_a_lip_coloured_chin_below_a_closed_mouth_is_not_taken_for_lip() -> None:
    """Touching the lower lip: the blob may not creep onto it frame by frame; it ends at
    most a lower lip's greatest thickness below the line between the lips."""
    results = track([draw(chin=0.0, seed=k) for k in range(30)])
    for result in results:
        assert lower_lip_error(result, 0.0) <= mouth._LOWER_LIP_MAX - LOWER_LIP + 0.03


def test_a_reddish_chin_below_an_open_mouth_is_not_joined_to_it() -> None:
    """Across the skin between the lower lip and the chin: not the open mouth's inside."""
    frames = [draw(seed=k) for k in range(12)]
    frames += [draw(0.15, chin=0.1, seed=20 + k) for k in range(10)]
    results = track(frames)
    for result in results[12:]:
        assert lower_lip_error(result, 0.15) <= 0.06
