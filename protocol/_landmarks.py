"""The ten parameters from 68-point face landmarks (OpenSeeFace or iBUG numbering).

This file is the executable definition of the geometry in docs/protocol.md: the
tracker, the bandwidth benchmark and the OpenSeeFace bridge all measure the face
this way. It knows point numberings and geometry; it knows nothing about video.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._params import PARAM_COUNT

__all__ = ["Scheme", "FaceGeometry", "face_geometry", "parameters_from_landmarks"]

Scheme = Literal["osf", "ibug"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class _Indices:
    pupil_right: tuple[int, ...]
    pupil_left: tuple[int, ...]
    lid_upper_right: tuple[int, ...]
    lid_lower_right: tuple[int, ...]
    lid_upper_left: tuple[int, ...]
    lid_lower_left: tuple[int, ...]
    brow_right: tuple[int, ...]
    brow_left: tuple[int, ...]
    corner_right: int
    corner_left: int
    lip_upper: int
    lip_lower: int


# "right"/"left" are the subject's own sides (right = image left for an unmirrored camera).
_OSF = _Indices(
    pupil_right=(66,),
    pupil_left=(67,),
    lid_upper_right=(37, 38),
    lid_lower_right=(40, 41),
    lid_upper_left=(43, 44),
    lid_lower_left=(46, 47),
    brow_right=(17, 18, 19, 20, 21),
    brow_left=(22, 23, 24, 25, 26),
    corner_right=58,
    corner_left=62,
    lip_upper=50,
    lip_lower=55,
)
_IBUG = _Indices(
    pupil_right=(36, 37, 38, 39, 40, 41),
    pupil_left=(42, 43, 44, 45, 46, 47),
    lid_upper_right=(37, 38),
    lid_lower_right=(40, 41),
    lid_upper_left=(43, 44),
    lid_lower_left=(46, 47),
    brow_right=(17, 18, 19, 20, 21),
    brow_left=(22, 23, 24, 25, 26),
    corner_right=48,
    corner_left=54,
    lip_upper=51,
    lip_lower=57,
)
_SCHEMES: dict[str, _Indices] = {"osf": _OSF, "ibug": _IBUG}


@dataclass(frozen=True, slots=True)
class FaceGeometry:
    """Feature points in source-frame pixels (x, y), y down."""

    pupil_left: FloatArray
    pupil_right: FloatArray
    lid_left: tuple[FloatArray, FloatArray]
    lid_right: tuple[FloatArray, FloatArray]
    brow_left: FloatArray
    brow_right: FloatArray
    corner_left: FloatArray
    corner_right: FloatArray
    lip_upper: FloatArray
    lip_lower: FloatArray


def _mean(points: FloatArray, indices: tuple[int, ...]) -> FloatArray:
    return np.asarray(points[list(indices)].mean(axis=0), dtype=np.float64)


def face_geometry(points: npt.ArrayLike, scheme: Scheme = "osf") -> FaceGeometry:
    """Pick the features out of a (68, 2) landmark array."""
    array = np.asarray(points, dtype=np.float64)
    if array.shape != (68, 2):
        raise ProtocolError(f"landmarks have shape {array.shape}, expected (68, 2)")
    ix = _SCHEMES[scheme]
    return FaceGeometry(
        pupil_left=_mean(array, ix.pupil_left),
        pupil_right=_mean(array, ix.pupil_right),
        lid_left=(_mean(array, ix.lid_upper_left), _mean(array, ix.lid_lower_left)),
        lid_right=(_mean(array, ix.lid_upper_right), _mean(array, ix.lid_lower_right)),
        brow_left=_mean(array, ix.brow_left),
        brow_right=_mean(array, ix.brow_right),
        corner_left=array[ix.corner_left],
        corner_right=array[ix.corner_right],
        lip_upper=array[ix.lip_upper],
        lip_lower=array[ix.lip_lower],
    )


def parameters_from_geometry(geometry: FaceGeometry, frame_size: tuple[int, int]) -> FloatArray:
    """Ten physical parameters (docs/protocol.md) from feature points; frame_size = (w, h).

    Returns NaN everywhere when the pupils coincide (no usable face scale).
    """
    g = geometry
    across = g.pupil_left - g.pupil_right
    ipd = float(np.hypot(*across))
    if not np.isfinite(ipd) or ipd < 1e-6:
        return np.full(PARAM_COUNT, np.nan)
    axis_x = across / ipd
    axis_down = np.array([-axis_x[1], axis_x[0]])
    mid = (g.pupil_left + g.pupil_right) / 2.0
    centre = (g.corner_left + g.corner_right) / 2.0

    def down(vector: FloatArray) -> float:
        return float(vector @ axis_down) / ipd

    width, height = frame_size
    return np.array(
        [
            mid[0] / width,
            mid[1] / height,
            float(np.arctan2(-across[1], across[0])),
            down(g.lid_left[1] - g.lid_left[0]),
            down(g.lid_right[1] - g.lid_right[0]),
            down(g.pupil_left - g.brow_left),
            down(g.pupil_right - g.brow_right),
            float(np.hypot(*(g.corner_left - g.corner_right))) / ipd,
            down(centre - g.lip_upper),
            down(g.lip_lower - centre),
        ]
    )


def parameters_from_landmarks(
    points: npt.ArrayLike, frame_size: tuple[int, int], scheme: Scheme = "osf"
) -> FloatArray:
    """Ten physical parameters from a (68, 2) landmark array in frame pixels."""
    return parameters_from_geometry(face_geometry(points, scheme), frame_size)
