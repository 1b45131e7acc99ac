"""MPEG-4 Face Animation Parameters (FAPs) <-> the ten inkface parameters.

This file knows the 68 FAPs, their units (FAPU) and how our ten parameters map onto
them; it knows nothing about files, bit layouts, sockets or time. Spec: docs/protocol.md "FAPs".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._params import (
    NEUTRAL,
    PARAM_COUNT,
    dequantise,
    quantise,
)

__all__ = [
    "AU",
    "DEFAULT_CALIBRATION",
    "FAP_COUNT",
    "FAP_NAMES",
    "FAP_UNITS",
    "PARAMETER_FAPS",
    "NEUTRAL_ON_GRID",
    "FaceCalibration",
    "fap_number",
    "faps_from_parameters",
    "parameters_from_faps",
]

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]

FAP_COUNT: Final = 68
AU: Final = 1e-5
"""The angle unit: one FAP step of a rotation is 1e-5 rad."""

# (name, unit) for FAP 1..68, from ISO/IEC 14496-2 Annex C as summed up in
# ../shared/data/fap/FAP_NOTES.md section 3. "-" = high-level FAP (no unit).
# fmt: off
_TABLE: Final = (
    ("viseme", "-"), ("expression", "-"),                                   # 1, 2
    ("open_jaw", "MNS"), ("lower_t_midlip", "MNS"),                         # 3, 4
    ("raise_b_midlip", "MNS"), ("stretch_l_cornerlip", "MW"),               # 5, 6
    ("stretch_r_cornerlip", "MW"), ("lower_t_lip_lm", "MNS"),               # 7, 8
    ("lower_t_lip_rm", "MNS"), ("raise_b_lip_lm", "MNS"),                   # 9, 10
    ("raise_b_lip_rm", "MNS"), ("raise_l_cornerlip", "MNS"),                # 11, 12
    ("raise_r_cornerlip", "MNS"), ("thrust_jaw", "MNS"),                    # 13, 14
    ("shift_jaw", "MW"), ("push_b_lip", "MNS"),                             # 15, 16
    ("push_t_lip", "MNS"), ("depress_chin", "MNS"),                         # 17, 18
    ("close_t_l_eyelid", "IRISD"), ("close_t_r_eyelid", "IRISD"),           # 19, 20
    ("close_b_l_eyelid", "IRISD"), ("close_b_r_eyelid", "IRISD"),           # 21, 22
    ("yaw_l_eyeball", "AU"), ("yaw_r_eyeball", "AU"),                       # 23, 24
    ("pitch_l_eyeball", "AU"), ("pitch_r_eyeball", "AU"),                   # 25, 26
    ("thrust_l_eyeball", "ES"), ("thrust_r_eyeball", "ES"),                 # 27, 28
    ("dilate_l_pupil", "IRISD"), ("dilate_r_pupil", "IRISD"),               # 29, 30
    ("raise_l_i_eyebrow", "ENS"), ("raise_r_i_eyebrow", "ENS"),             # 31, 32
    ("raise_l_m_eyebrow", "ENS"), ("raise_r_m_eyebrow", "ENS"),             # 33, 34
    ("raise_l_o_eyebrow", "ENS"), ("raise_r_o_eyebrow", "ENS"),             # 35, 36
    ("squeeze_l_eyebrow", "ES"), ("squeeze_r_eyebrow", "ES"),               # 37, 38
    ("puff_l_cheek", "ES"), ("puff_r_cheek", "ES"),                         # 39, 40
    ("lift_l_cheek", "ENS"), ("lift_r_cheek", "ENS"),                       # 41, 42
    ("shift_tongue_tip", "MW"), ("raise_tongue_tip", "MNS"),                # 43, 44
    ("thrust_tongue_tip", "MW"), ("raise_tongue", "MNS"),                   # 45, 46
    ("tongue_roll", "AU"), ("head_pitch", "AU"),                            # 47, 48
    ("head_yaw", "AU"), ("head_roll", "AU"),                                # 49, 50
    ("lower_t_midlip_o", "MNS"), ("raise_b_midlip_o", "MNS"),               # 51, 52
    ("stretch_l_cornerlip_o", "MW"), ("stretch_r_cornerlip_o", "MW"),       # 53, 54
    ("lower_t_lip_lm_o", "MNS"), ("lower_t_lip_rm_o", "MNS"),               # 55, 56
    ("raise_b_lip_lm_o", "MNS"), ("raise_b_lip_rm_o", "MNS"),               # 57, 58
    ("raise_l_cornerlip_o", "MNS"), ("raise_r_cornerlip_o", "MNS"),         # 59, 60
    ("stretch_l_nose", "ENS"), ("stretch_r_nose", "ENS"),                   # 61, 62
    ("raise_nose", "ENS"), ("bend_nose", "ENS"),                            # 63, 64
    ("raise_l_ear", "ENS"), ("raise_r_ear", "ENS"),                         # 65, 66
    ("pull_l_ear", "ENS"), ("pull_r_ear", "ENS"),                           # 67, 68
)
# fmt: on
FAP_NAMES: Final[tuple[str, ...]] = tuple(name for name, _ in _TABLE)
FAP_UNITS: Final[tuple[str, ...]] = tuple(unit for _, unit in _TABLE)

# Assumed proportions (docs/protocol.md "FAPs"): our tracker does not see the nose.
DEFAULT_ENS0: Final = 0.63  # pupil line -> bottom of the nose, IPD (~40 mm / 63 mm)
DEFAULT_MNS0: Final = 0.33  # bottom of the nose -> inner upper lip, IPD (~21 mm / 63 mm)
DEFAULT_IPD_WIDTH: Final = 0.12  # IPD as a fraction of the frame width (webcam framing)
DEFAULT_IPD_HEIGHT: Final = 0.16  # IPD as a fraction of the frame height (4:3 frame)
PIVOT_LEVER: Final = 1.35  # pupils -> top of the spine (7.1), IPD (~85 mm)
UPPER_LID_SHARE: Final = 0.8  # share of an eye's closing done by the upper lid

# FAP numbers that faps_from_parameters fills in (the mask it returns).
_UPPER_LIP = (4, 8, 9, 51, 55, 56)
_LOWER_LIP = (5, 10, 11, 52, 57, 58)
_CORNER_RAISE = (12, 13, 59, 60)
PARAMETER_FAPS: Final[tuple[int, ...]] = tuple(
    sorted(
        (3, 6, 7, 53, 54, 19, 20, 21, 22, 31, 32, 33, 34, 35, 36, 48, 49, 50)
        + _UPPER_LIP
        + _LOWER_LIP
        + _CORNER_RAISE
    )
)

# Where parameters_from_faps reads each quantity: the first group with a masked FAP wins,
# and the masked members of that group are averaged.
_Sources = tuple[tuple[int, ...], ...]
_SRC_UPPER_LIP: Final[_Sources] = ((51,), (4,), (55, 56), (8, 9))
_SRC_LOWER_LIP: Final[_Sources] = ((52,), (5,), (57, 58), (10, 11))
_SRC_STRETCH_L: Final[_Sources] = ((53,), (6,))
_SRC_STRETCH_R: Final[_Sources] = ((54,), (7,))
_SRC_RAISE_L: Final[_Sources] = ((59,), (12,))
_SRC_RAISE_R: Final[_Sources] = ((60,), (13,))
_SRC_BROW_L: Final[_Sources] = ((31, 33, 35),)
_SRC_BROW_R: Final[_Sources] = ((32, 34, 36),)


_CALIBRATION_FIELDS: Final = ("irisd0", "ens0", "mns0", "mw0", "ipd_width", "ipd_height")


def fap_number(name: str) -> int:
    """FAP number (1..68) of the FAP called ``name``; ProtocolError for an unknown name."""
    try:
        return FAP_NAMES.index(name) + 1
    except ValueError:
        raise ProtocolError(f"unknown FAP name {name!r}") from None


def _positive(field: str, value: float) -> float:
    if not np.isfinite(value) or value <= 0.0:
        raise ProtocolError(f"calibration {field} is {value!r}, it must be a finite number > 0")
    return float(value)


@dataclass(frozen=True, slots=True)
class FaceCalibration:
    """The FAP units of one face, in IPD units, plus the neutral parameter vector.

    Every FAPU is the neutral-face distance X0 divided by 1024 (``fapu``); AU is 1e-5 rad.
    Build one with ``from_neutral`` (e.g. ``from_neutral(load_profile(path).neutral)``).
    """

    neutral: tuple[float, ...]
    """The neutral face's ten physical parameters (docs/architecture.md order)."""
    irisd0: float
    """IRISD0: neutral upper-to-lower eyelid distance (mean of both eyes), IPD."""
    ens0: float = DEFAULT_ENS0
    """ENS0: pupil line to the bottom of the nose, IPD (assumed; not tracked)."""
    mns0: float = DEFAULT_MNS0
    """MNS0: bottom of the nose to the inner upper lip, IPD (assumed; not tracked)."""
    mw0: float = 0.82
    """MW0: neutral distance between the lip corners, IPD."""
    ipd_width: float = DEFAULT_IPD_WIDTH
    """IPD as a fraction of the frame width (pupil translation <-> head yaw proxy)."""
    ipd_height: float = DEFAULT_IPD_HEIGHT
    """IPD as a fraction of the frame height (pupil translation <-> head pitch proxy)."""

    def __post_init__(self) -> None:
        if len(self.neutral) != PARAM_COUNT or not all(np.isfinite(self.neutral)):
            raise ProtocolError(
                f"calibration neutral has {len(self.neutral)} values, "
                f"expected {PARAM_COUNT} finite numbers"
            )
        for field in _CALIBRATION_FIELDS:
            _positive(field, getattr(self, field))

    @classmethod
    def from_neutral(
        cls,
        neutral: npt.ArrayLike,
        *,
        ens0: float = DEFAULT_ENS0,
        mns0: float = DEFAULT_MNS0,
        ipd_width: float = DEFAULT_IPD_WIDTH,
        ipd_height: float = DEFAULT_IPD_HEIGHT,
    ) -> FaceCalibration:
        """Calibration from a neutral (10,) parameter vector (ES0, IRISD0, MW0 measured)."""
        vector = np.asarray(neutral, dtype=np.float64)
        if vector.shape != (PARAM_COUNT,):
            raise ProtocolError(
                f"calibration neutral has shape {vector.shape}, expected ({PARAM_COUNT},)"
            )
        return cls(
            neutral=tuple(float(v) for v in vector),
            irisd0=float(vector[3:5].mean()),
            ens0=ens0,
            mns0=mns0,
            mw0=float(vector[7]),
            ipd_width=ipd_width,
            ipd_height=ipd_height,
        )

    @property
    def es0(self) -> float:
        """ES0: the pupil distance, which is the IPD itself, so exactly 1."""
        return 1.0

    @property
    def neutral_array(self) -> FloatArray:
        return np.array(self.neutral, dtype=np.float64)

    def fapu(self, unit: str) -> float:
        """Size of one FAP step in ``unit`` ("ES", "IRISD", ...): IPD, or rad for "AU"."""
        sizes = {
            "ES": self.es0,
            "IRISD": self.irisd0,
            "ENS": self.ens0,
            "MNS": self.mns0,
            "MW": self.mw0,
        }
        if unit == "AU":
            return AU
        if unit not in sizes:
            raise ProtocolError(f"unknown FAP unit {unit!r}; known: AU, {', '.join(sizes)}")
        return sizes[unit] / 1024.0

    def to_metadata(self) -> dict[str, object]:
        """A msgpack-able dict (for recording metadata); ``from_metadata`` reverses it."""
        return {
            "neutral": list(self.neutral),
            "irisd0": self.irisd0,
            "ens0": self.ens0,
            "mns0": self.mns0,
            "mw0": self.mw0,
            "ipd_width": self.ipd_width,
            "ipd_height": self.ipd_height,
        }

    @classmethod
    def from_metadata(cls, data: object) -> FaceCalibration:
        """Inverse of ``to_metadata``; ProtocolError naming the field when it is malformed."""
        if not isinstance(data, dict):
            raise ProtocolError(f"calibration metadata is a {type(data).__name__}, expected a map")
        try:
            neutral = tuple(float(v) for v in data["neutral"])
            fields = {k: float(data[k]) for k in _CALIBRATION_FIELDS}
        except (KeyError, TypeError, ValueError) as error:
            raise ProtocolError(f"calibration metadata is malformed: {error!r}") from None
        return cls(neutral=neutral, **fields)


NEUTRAL_ON_GRID: Final = dequantise(quantise(NEUTRAL))
"""protocol.NEUTRAL as a receiver sees it (its 8-bit codes, dequantised)."""

DEFAULT_CALIBRATION: Final = FaceCalibration.from_neutral(NEUTRAL_ON_GRID)
"""The documented default face: NEUTRAL_ON_GRID, assumed ENS0/MNS0, webcam framing.

On the code grid, so the neutral codes give FAPs of exactly 0 and FAPs of 0 give them back."""


def _round(values: FloatArray) -> IntArray:
    """Round half away from zero to int64, saturating at +-2**31 - 1."""
    limited = np.clip(values, -(2.0**31 - 1), 2.0**31 - 1)
    return (np.sign(limited) * np.floor(np.abs(limited) + 0.5)).astype(np.int64)


def faps_from_parameters(
    params: npt.ArrayLike, calibration: FaceCalibration = DEFAULT_CALIBRATION
) -> tuple[IntArray, BoolArray]:
    """Physical parameters (..., 10) -> FAP values (..., 68) int64 and their mask (..., 68).

    Column j holds FAP j + 1; the mask sets exactly ``PARAMETER_FAPS``. NaN is refused.
    """
    p = np.asarray(params, dtype=np.float64)
    if p.shape[-1:] != (PARAM_COUNT,):
        raise ProtocolError(
            f"parameter array has shape {p.shape}, the last axis must be {PARAM_COUNT}"
        )
    if np.isnan(p).any():
        raise ProtocolError("parameter array holds NaN; FAP frames need a tracked face")
    c, n = calibration, calibration.neutral_array
    out = np.zeros(p.shape[:-1] + (FAP_COUNT,), dtype=np.int64)

    def put(faps: tuple[int, ...], value: IntArray) -> None:
        for fap in faps:
            out[..., fap - 1] = value

    for index, upper, lower in ((3, 19, 21), (4, 20, 22)):
        total = _round((n[index] - p[..., index]) / c.fapu("IRISD"))
        top = _round(UPPER_LID_SHARE * total.astype(np.float64))
        put((upper,), top)
        put((lower,), total - top)
    put((31, 33, 35), _round((p[..., 5] - n[5]) / c.fapu("ENS")))
    put((32, 34, 36), _round((p[..., 6] - n[6]) / c.fapu("ENS")))
    put((6, 7, 53, 54), _round((p[..., 7] - n[7]) / 2.0 / c.fapu("MW")))
    put(_UPPER_LIP, _round(-(p[..., 8] - n[8]) / c.fapu("MNS")))
    lower_lip = _round(-(p[..., 9] - n[9]) / c.fapu("MNS"))
    put(_LOWER_LIP, lower_lip)
    put((3,), np.maximum(0, -lower_lip))
    put((50,), _round((p[..., 2] - n[2]) / AU))
    put((49,), _round((p[..., 0] - n[0]) / c.ipd_width / PIVOT_LEVER / AU))
    put((48,), _round((p[..., 1] - n[1]) / c.ipd_height / PIVOT_LEVER / AU))
    mask = np.zeros(out.shape, dtype=np.bool_)
    mask[..., [fap - 1 for fap in PARAMETER_FAPS]] = True
    return out, mask


def _pick(values: FloatArray, mask: BoolArray, sources: _Sources) -> FloatArray:
    """Per frame, the mean of the masked FAPs of the first source group that has any."""
    result = np.zeros(values.shape[:-1], dtype=np.float64)
    found = np.zeros(values.shape[:-1], dtype=np.bool_)
    for group in sources:
        columns = [fap - 1 for fap in group]
        count = mask[..., columns].sum(axis=-1)
        total = np.where(mask[..., columns], values[..., columns], 0.0).sum(axis=-1)
        use = (count > 0) & ~found
        result = np.where(use, total / np.maximum(count, 1), result)
        found |= count > 0
    return result


def parameters_from_faps(
    values: npt.ArrayLike, mask: npt.ArrayLike, calibration: FaceCalibration = DEFAULT_CALIBRATION
) -> FloatArray:
    """FAP values (..., 68) and mask (..., 68) -> physical parameters (..., 10) float64.

    Unmasked FAPs count as 0 (neutral). FAPs the ten parameters cannot show (gaze,
    cheeks, tongue, nose, ears, visemes, ...) are ignored.
    """
    v = np.asarray(values, dtype=np.float64)
    m = np.asarray(mask, dtype=np.bool_)
    if v.shape[-1:] != (FAP_COUNT,):
        raise ProtocolError(f"FAP array has shape {v.shape}, the last axis must be {FAP_COUNT}")
    try:
        m = np.broadcast_to(m, v.shape)
    except ValueError:
        raise ProtocolError(f"FAP mask has shape {m.shape}, the values have {v.shape}") from None
    c, n = calibration, calibration.neutral_array

    def fap(number: int) -> FloatArray:
        return np.where(m[..., number - 1], v[..., number - 1], 0.0)

    out = np.empty(v.shape[:-1] + (PARAM_COUNT,), dtype=np.float64)
    out[..., 0] = n[0] + fap(49) * AU * PIVOT_LEVER * c.ipd_width
    out[..., 1] = n[1] + fap(48) * AU * PIVOT_LEVER * c.ipd_height
    out[..., 2] = n[2] + fap(50) * AU
    out[..., 3] = n[3] - (fap(19) + fap(21)) * c.fapu("IRISD")
    out[..., 4] = n[4] - (fap(20) + fap(22)) * c.fapu("IRISD")
    out[..., 5] = n[5] + _pick(v, m, _SRC_BROW_L) * c.fapu("ENS")
    out[..., 6] = n[6] + _pick(v, m, _SRC_BROW_R) * c.fapu("ENS")
    stretch = _pick(v, m, _SRC_STRETCH_L) + _pick(v, m, _SRC_STRETCH_R)
    out[..., 7] = n[7] + stretch * c.fapu("MW")
    corners = (_pick(v, m, _SRC_RAISE_L) + _pick(v, m, _SRC_RAISE_R)) / 2.0
    upper_up = -_pick(v, m, _SRC_UPPER_LIP)
    has_lower = m[..., [f - 1 for group in _SRC_LOWER_LIP for f in group]].any(axis=-1)
    lower_up = np.where(has_lower, _pick(v, m, _SRC_LOWER_LIP), -fap(3))
    out[..., 8] = n[8] + (upper_up - corners) * c.fapu("MNS")
    out[..., 9] = n[9] + (corners - lower_up) * c.fapu("MNS")
    return out
