"""The ten face parameters: names, physical units, ranges and 8-bit quantisation.

This file knows what each parameter means and how it maps to a byte; it knows nothing
about framing, time or sockets. The normative description is docs/protocol.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError

__all__ = [
    "PARAMETERS",
    "PARAM_COUNT",
    "ParameterSpec",
    "NEUTRAL",
    "MOUTH_SLICE",
    "EYES_SLICE",
    "POSE_SLICE",
    "quantise",
    "dequantise",
    "quantisation_step",
    "param_index",
]


@dataclass(frozen=True, slots=True)
class ParameterSpec:
    """One of the ten parameters.

    ``low``/``high`` are the physical values that byte 0 and byte 255 stand for.
    """

    index: int
    name: str
    unit: str
    low: float
    high: float
    neutral: float
    meaning: str


# Distances are in units of the inter-pupil distance (IPD) measured in the same frame,
# so a value means the same for every user and every camera distance. Heights are
# measured along the face's own vertical axis (perpendicular to the inter-pupil line).
PARAMETERS: Final[tuple[ParameterSpec, ...]] = (
    ParameterSpec(
        0,
        "pupil_x",
        "frame width",
        0.0,
        1.0,
        0.5,
        "x of the midpoint between the pupils, 0 = left edge, 1 = right edge of the frame",
    ),
    ParameterSpec(
        1,
        "pupil_y",
        "frame height",
        0.0,
        1.0,
        0.45,
        "y of the midpoint between the pupils, 0 = top edge, 1 = bottom edge",
    ),
    ParameterSpec(
        2,
        "angle",
        "rad",
        -0.7854,
        0.7854,
        0.0,
        "angle of the line from the subject's right pupil to their left pupil, "
        "counter-clockwise positive as the viewer sees it (head roll)",
    ),
    ParameterSpec(
        3,
        "eyelid_left",
        "IPD",
        0.0,
        0.32,
        0.11,
        "distance from upper to lower eyelid of the subject's left eye",
    ),
    ParameterSpec(
        4,
        "eyelid_right",
        "IPD",
        0.0,
        0.32,
        0.11,
        "distance from upper to lower eyelid of the subject's right eye",
    ),
    ParameterSpec(
        5,
        "brow_left",
        "IPD",
        0.0,
        0.8,
        0.28,
        "height of the subject's left eyebrow above the left pupil",
    ),
    ParameterSpec(
        6,
        "brow_right",
        "IPD",
        0.0,
        0.8,
        0.28,
        "height of the subject's right eyebrow above the right pupil",
    ),
    ParameterSpec(7, "mouth_width", "IPD", 0.0, 1.6, 0.82, "distance between the mouth corners"),
    ParameterSpec(
        8,
        "lip_upper",
        "IPD",
        -0.3,
        0.5,
        0.10,
        "height of the upper lip's outer edge above the mouth centre "
        "(the midpoint of the corners); positive = up",
    ),
    ParameterSpec(
        9,
        "lip_lower",
        "IPD",
        -0.3,
        1.0,
        0.15,
        "depth of the lower lip's outer edge below the mouth centre; positive = down",
    ),
)

PARAM_COUNT: Final = len(PARAMETERS)
NEUTRAL: Final = np.array([p.neutral for p in PARAMETERS], dtype=np.float64)
POSE_SLICE: Final = slice(0, 3)
EYES_SLICE: Final = slice(3, 7)
MOUTH_SLICE: Final = slice(7, 10)

_LOW = np.array([p.low for p in PARAMETERS], dtype=np.float64)
_HIGH = np.array([p.high for p in PARAMETERS], dtype=np.float64)


def param_index(name: str) -> int:
    """Index of the parameter called ``name``; ProtocolError for an unknown name."""
    for spec in PARAMETERS:
        if spec.name == name:
            return spec.index
    raise ProtocolError(
        f"unknown parameter {name!r}; known: {', '.join(p.name for p in PARAMETERS)}"
    )


def quantisation_step() -> npt.NDArray[np.float64]:
    """Physical size of one code step per parameter, shape (10,)."""
    return (_HIGH - _LOW) / 255.0


def quantise(values: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    """Physical values (..., 10) -> codes (..., 10) uint8.

    Rounds half away from zero to the nearest code and saturates out-of-range values at
    0 or 255. NaN is refused with a ProtocolError (a frame without a face is flagged,
    not encoded as a value).
    """
    array = np.asarray(values, dtype=np.float64)
    if array.shape[-1:] != (PARAM_COUNT,):
        raise ProtocolError(
            f"parameter vector has shape {array.shape}, the last axis must be {PARAM_COUNT}"
        )
    if np.isnan(array).any():
        raise ProtocolError("parameter vector holds NaN; mark the frame as not tracked instead")
    scaled = (array - _LOW) / (_HIGH - _LOW) * 255.0
    codes = np.floor(np.clip(scaled, 0.0, 255.0) + 0.5)
    return codes.astype(np.uint8)


def dequantise(codes: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Codes (..., 10) uint8 -> physical values (..., 10) float64 (the inverse of quantise)."""
    array = np.asarray(codes)
    if array.shape[-1:] != (PARAM_COUNT,):
        raise ProtocolError(
            f"code vector has shape {array.shape}, the last axis must be {PARAM_COUNT}"
        )
    return _LOW + array.astype(np.float64) / 255.0 * (_HIGH - _LOW)
