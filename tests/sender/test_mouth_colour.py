"""The mouth on made-up faces of many skin and lip colours (issue 16): the lip/skin model
is learnt from the face itself, so the corners land on the lips' ends for light and dark
skin, pale and strong lips; shading (darker skin, same colour) is not taken for lip; a
mouth whose colour fades over a part of it for a frame is whole again the next frame;
a corner is placed to the sub-pixel where the lip score crosses the threshold.

Faces are drawn at 4x and shrunk (``INTER_AREA``), so lip edges are anti-aliased like a
camera's, with a little noise. IPD 100 px; the mouth's corners 0.35 IPD either side of
the face's vertical, 1.1 IPD below the pupils."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from inkface.sender import _track_mouth as mouth
from inkface.sender._track_util import FaceAxes

Image = npt.NDArray[np.uint8]
SIZE = 320
IPD = 100.0
PUPILS = (np.array([110.0, 100.0]), np.array([210.0, 100.0]))  # subject's right, left
AXES = FaceAxes.from_pupils(*PUPILS)
MOUTH_Y = 100.0 + 1.1 * IPD
HALF_WIDTH = 0.35 * IPD
SUPER = 4

# (skin BGR, lip BGR): light skin / pink lips, medium / rose, dark / dark violet-red,
# dark / red lipstick, light / pale lips close to the skin.
TONES = {
    "light-pink": ((165, 180, 225), (135, 125, 205)),
    "medium-rose": ((105, 140, 190), (95, 85, 165)),
    "dark-violet": ((55, 75, 110), (62, 45, 92)),
    "dark-lipstick": ((55, 75, 110), (45, 35, 150)),
    "light-pale": ((160, 175, 215), (150, 150, 210)),
}


def draw_face(
    skin: tuple[int, int, int],
    lip: tuple[int, int, int],
    *,
    dx: float = 0.0,
    shadow: float = 1.0,
    faded_right: bool = False,
    seed: int = 0,
) -> Image:
    """A face-coloured frame with a closed mouth (two lips and the dark line between
    them), shifted ``dx`` px; ``shadow`` < 1 darkens the skin under the lower lip and
    beside the corners by that factor (same chroma); ``faded_right`` paints the image-right
    half of the lips in skin colour (a highlight, motion blur)."""
    n = SIZE * SUPER
    ys, xs = (np.mgrid[0:n, 0:n].astype(np.float64) + 0.5) / SUPER
    image = np.empty((n, n, 3), np.float64)
    image[:] = skin
    x = (xs - (160.0 + dx)) / HALF_WIDTH
    y = ys - MOUTH_Y
    profile = np.sqrt(np.clip(1.0 - x * x, 0.0, 1.0))
    upper = (y <= 0) & (-y <= 0.1 * IPD * profile) & (np.abs(x) < 1.0)
    lower = (y > 0) & (y <= 0.13 * IPD * profile) & (np.abs(x) < 1.0)
    if shadow < 1.0:
        under = (y > 0.13 * IPD * profile + 2) & (y < 0.13 * IPD * profile + 18) & (np.abs(x) < 0.9)
        beside = (np.abs(x) > 1.05) & (np.abs(x) < 1.5) & (np.abs(y) < 12)
        image[under | beside] *= shadow
    lips = upper | lower
    image[lips] = lip
    if faded_right:
        image[lips & (x > 0.1)] = skin
    line = (np.abs(y) < 1.0) & (np.abs(x) < 1.0)
    image[line] = np.array(lip, np.float64) * 0.45
    import cv2

    small = cv2.resize(image, (SIZE, SIZE), interpolation=cv2.INTER_AREA)
    noise = np.random.default_rng(seed).normal(0.0, 2.0, small.shape)
    return np.clip(small + noise, 0, 255).astype(np.uint8)


def corners_truth(dx: float = 0.0) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(subject's left corner, subject's right corner), frame pixels."""
    return (
        np.array([160.0 + dx + HALF_WIDTH, MOUTH_Y]),
        np.array([160.0 + dx - HALF_WIDTH, MOUTH_Y]),
    )


def track(frames: list[Image]) -> list[mouth.MouthResult | None]:
    model = mouth.learn_mouth(frames[0], AXES)
    assert model is not None, "no mouth learnt"
    return [mouth.track_mouth(f, AXES, model, 0.02, max_adapt_area=1.5) for f in frames]


def corner_error(result: mouth.MouthResult, dx: float = 0.0) -> float:
    left, right = corners_truth(dx)
    return (
        max(
            float(np.hypot(*(result.corner_left - left))),
            float(np.hypot(*(result.corner_right - right))),
        )
        / IPD
    )


@pytest.mark.parametrize("tone", sorted(TONES))
def test_corners_land_on_the_lips_ends_for_any_skin_and_lip_colour(tone: str) -> None:
    skin, lip = TONES[tone]
    results = track([draw_face(skin, lip, seed=k) for k in range(6)])
    for result in results:
        assert result is not None
        assert corner_error(result) <= 0.05
        assert abs(result.lip_lower[1] - (MOUTH_Y + 0.13 * IPD)) / IPD <= 0.06


@pytest.mark.parametrize("tone", ["dark-violet", "medium-rose"])
def test_shading_is_not_taken_for_lip(tone: str) -> None:
    """The shadow under the lower lip and the folds beside the corners are the skin's
    colour, darker: the lips' ends and the lower lip stay where they are."""
    skin, lip = TONES[tone]
    results = track([draw_face(skin, lip, shadow=0.55, seed=k) for k in range(8)])
    for result in results:
        assert result is not None
        assert corner_error(result) <= 0.05
        assert abs(result.lip_lower[1] - (MOUTH_Y + 0.13 * IPD)) / IPD <= 0.06


def test_the_chroma_veto_marks_shadow_and_spares_lips() -> None:
    skin, lip = TONES["dark-violet"]
    frame = draw_face(skin, lip, shadow=0.55)
    model = mouth.learn_mouth(frame, AXES)
    assert model is not None
    patch = mouth.mouth_patch(frame, AXES)
    assert model.veto is not None
    veto = model.veto.skin(mouth.lip_features(patch.image))
    row = int(round(mouth.patch_y(1.1 + 0.2)))  # the shadow under the lower lip
    lip_row = int(round(mouth.patch_y(1.1 + 0.06)))  # the lower lip
    centre = int(round(mouth.patch_x(0.0)))
    assert veto[row, centre - 5 : centre + 5].mean() > 0.8
    assert veto[lip_row, centre - 5 : centre + 5].mean() < 0.2


def test_a_grey_picture_has_no_chroma_to_veto_with() -> None:
    skin, lip = (150, 150, 150), (95, 95, 95)
    frame = draw_face(skin, lip)
    model = mouth.learn_mouth(frame, AXES)
    if model is None:
        pytest.skip("no mouth learnt on grey")
    assert model.veto is None


def test_a_mouth_faded_for_a_frame_is_whole_again_the_next() -> None:
    """With the search grown only from last frame's blob, a half blob would take several
    frames to grow back; the usual width is always searched."""
    skin, lip = TONES["light-pink"]
    frames = [draw_face(skin, lip, seed=k) for k in range(14)]
    frames.append(draw_face(skin, lip, faded_right=True, seed=99))
    frames.append(draw_face(skin, lip, seed=100))
    results = track(frames)
    faded, after = results[-2], results[-1]
    assert faded is None or corner_error(faded) > 0.1  # half the mouth is skin coloured
    assert after is not None
    assert corner_error(after) <= 0.05


def test_a_corner_is_placed_where_the_lip_score_crosses_the_threshold() -> None:
    """Sub-pixel: the blob's last pixel centre is inside the lip boundary; the corner goes
    to where the score (minus the threshold) crosses zero toward the next pixel out."""
    excess = np.zeros((5, 10), np.float32)
    excess[2, :7] = 3.0
    excess[2, 7] = -1.0  # the crossing is 3/4 of the way from column 6 to column 7
    refined = mouth._refine_end(excess, np.array([6.0, 2.0]), 1)
    assert refined[0] == pytest.approx(6.75)
    excess[2, 7] = 1.0  # the next pixel is lip too: not the end, left as it is
    assert mouth._refine_end(excess, np.array([6.0, 2.0]), 1)[0] == 6.0
    assert mouth._crossing(1.0, -1.0) == pytest.approx(0.5)
