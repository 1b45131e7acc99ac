"""Small geometry helpers shared by the tracker's parts: face axes, peaks, patches.

This file knows pixels and vectors; it knows nothing about faces.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Image = npt.NDArray[np.uint8]


@dataclass(frozen=True, slots=True)
class FaceAxes:
    """The face's own frame: ``across`` points from the subject's right pupil to their
    left pupil (image left to right when upright), ``down`` is perpendicular to it,
    pointing to the chin; ``scale`` is the inter-pupil distance in pixels."""

    origin: FloatArray
    across: FloatArray
    down: FloatArray
    scale: float

    @staticmethod
    def from_pupils(pupil_right: FloatArray, pupil_left: FloatArray) -> FaceAxes:
        vector = pupil_left - pupil_right
        scale = float(np.hypot(*vector))
        across = vector / max(scale, 1e-9)
        down = np.array([-across[1], across[0]])
        return FaceAxes((pupil_left + pupil_right) / 2.0, across, down, scale)

    def point(self, x: float, y: float) -> FloatArray:
        """Frame pixel of the face-frame point (x, y) in IPD units from the pupil midpoint."""
        return self.origin + self.scale * (x * self.across + y * self.down)

    def local(self, points: FloatArray) -> FloatArray:
        """Face-frame coordinates (IPD units) of frame pixels (..., 2)."""
        rel = (np.asarray(points, dtype=np.float64) - self.origin) / self.scale
        return np.stack([rel @ self.across, rel @ self.down], axis=-1)

    @property
    def angle(self) -> float:
        """Roll, counter-clockwise positive as the viewer sees it (protocol convention)."""
        return float(np.arctan2(-self.across[1], self.across[0]))


def parabolic_peak(values: npt.NDArray[np.floating], index: int) -> float:
    """Sub-sample position of the maximum at ``index`` of a 1-D array (parabola fit)."""
    if 0 < index < len(values) - 1:
        left, centre, right = (
            float(values[index - 1]),
            float(values[index]),
            float(values[index + 1]),
        )
        denominator = left - 2.0 * centre + right
        if denominator < 0.0:
            return index + min(max(0.5 * (left - right) / denominator, -0.5), 0.5)
    return float(index)


def peak_2d(
    response: npt.NDArray[np.floating], mask: npt.NDArray[np.bool_] | None = None
) -> tuple[float, float, float] | None:
    """(x, y, value) of the maximum of ``response`` (where ``mask``), sub-pixel; None if
    the mask is empty."""
    if mask is not None:
        if not mask.any():
            return None
        masked = np.where(mask, response, -np.inf)
    else:
        masked = response
    flat = int(np.argmax(masked))
    y, x = divmod(flat, response.shape[1])
    value = float(response[y, x])
    return parabolic_peak(response[y, :], x), parabolic_peak(response[:, x], y), value


@dataclass(frozen=True, slots=True)
class Patch:
    """A face-aligned, scale-normalised picture cut out of a frame.

    Patch pixel (u, v) shows the frame point ``centre + ((u - cu) across + (v - cv) down)
    * scale / px``, where (cu, cv) = ``anchor``: rolling the head or moving the camera
    closer leaves the patch unchanged, so templates and kernel sizes are fixed numbers.
    """

    image: npt.NDArray[np.uint8]
    to_frame: FloatArray  # (2, 3) affine: patch pixel -> frame pixel
    anchor: FloatArray  # patch pixel of ``centre``
    px: float  # patch pixels per IPD

    def frame_points(self, points: npt.ArrayLike) -> FloatArray:
        p = np.asarray(points, dtype=np.float64)
        return np.asarray(p @ self.to_frame[:, :2].T + self.to_frame[:, 2])


def cut_patch(
    frame: Image,
    centre: FloatArray,
    axes: FaceAxes,
    px: float,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
) -> Patch:
    """Cut the face-frame rectangle x_range x y_range (IPD units, relative to ``centre``)
    out of ``frame`` at ``px`` pixels per IPD (bilinear; outside the frame is replicated)."""
    width = int(round((x_range[1] - x_range[0]) * px)) + 1
    height = int(round((y_range[1] - y_range[0]) * px)) + 1
    anchor = np.array([-x_range[0] * px, -y_range[0] * px])
    a = axes.scale / px
    (across_x, across_y), (down_x, down_y) = axes.across.tolist(), axes.down.tolist()
    linear = np.array([[a * across_x, a * down_x], [a * across_y, a * down_y]])
    to_frame = np.empty((2, 3))
    to_frame[:, :2] = linear
    to_frame[:, 2] = centre - linear @ anchor
    image = cv2.warpAffine(
        frame,
        to_frame,
        (width, height),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return Patch(cast(Image, image), to_frame, anchor, px)
