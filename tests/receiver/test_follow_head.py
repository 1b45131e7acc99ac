"""``--follow-head`` (issue 16): a face drifting out of the camera's view doesn't slide the
cartoon off the canvas with "clamp"; "on" follows freely, "off" stays centred."""

from __future__ import annotations

import numpy as np
import pytest

from inkface.protocol import NEUTRAL
from inkface.receiver.artset import load_artset
from inkface.receiver.reference import CLAMP_OUTSIDE, canvas_to_output, head_box

SIZE = (640, 480)


def _box_on_output(matrix: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    x0, y0, x1, y1 = box
    corners = np.array([[x0, y0, 1], [x1, y0, 1], [x0, y1, 1], [x1, y1, 1]], dtype=np.float64)
    out = corners @ matrix.T
    return np.array([out[:, 0].min(), out[:, 1].min(), out[:, 0].max(), out[:, 1].max()])


def _inside_fraction(box: np.ndarray) -> tuple[float, float]:
    width, height = box[2] - box[0], box[3] - box[1]
    seen_x = min(box[2], SIZE[0]) - max(box[0], 0.0)
    seen_y = min(box[3], SIZE[1]) - max(box[1], 0.0)
    return seen_x / width, seen_y / height


@pytest.mark.parametrize("name", ["ink", "monster"])
@pytest.mark.parametrize("pupil", [(0.0, 0.45), (1.0, 0.45), (0.5, 0.0), (0.5, 1.0), (1.0, 1.0)])
def test_clamp_keeps_most_of_the_head_in_the_frame(name: str, pupil: tuple[float, float]) -> None:
    artset = load_artset(name)
    params = np.array(NEUTRAL, dtype=np.float64)
    params[0:2] = pupil  # the face at the camera image's edge
    box = head_box(artset)
    free = _inside_fraction(_box_on_output(canvas_to_output(artset, params, SIZE, "on"), box))
    clamped = _box_on_output(canvas_to_output(artset, params, SIZE, "clamp"), box)
    assert min(free) < 1 - CLAMP_OUTSIDE - 0.05  # "on" slides it well out: the old behaviour
    assert min(_inside_fraction(clamped)) >= 1 - CLAMP_OUTSIDE - 1e-9


def test_small_moves_are_followed_and_off_stays_centred() -> None:
    artset = load_artset("ink")
    params = np.array(NEUTRAL, dtype=np.float64)
    params[0] += 0.02  # a small move: followed exactly, also when clamped
    on = canvas_to_output(artset, params, SIZE, "on")
    np.testing.assert_allclose(canvas_to_output(artset, params, SIZE, "clamp"), on)
    off = canvas_to_output(artset, params, SIZE, "off")
    np.testing.assert_allclose(off, canvas_to_output(artset, NEUTRAL, SIZE, "on"))
    with pytest.raises(ValueError, match="follow_head"):
        canvas_to_output(artset, params, SIZE, "sideways")  # type: ignore[arg-type]
