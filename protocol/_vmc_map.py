"""VMC blendshapes <-> our ten parameters: the art-set-independent mapping.

This file knows blendshape names (VRM 0.x/1.0 presets, ARKit's 52) and the full-scale
table (docs/bridges.md); it knows nothing about OSC, bytes or sockets (``_vmc.py``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType
from typing import Final

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._params import NEUTRAL, PARAM_COUNT, PARAMETERS

__all__ = [
    "ARKIT_BLENDSHAPES",
    "FULL_SCALE",
    "VRM_PRESETS",
    "blendshapes_from_parameters",
    "canonical_blendshape",
    "parameters_from_blendshapes",
]

FloatArray = npt.NDArray[np.float64]

VRM_PRESETS: Final = (
    "A",
    "I",
    "U",
    "E",
    "O",
    "Blink",
    "Blink_L",
    "Blink_R",
    "Joy",
    "Angry",
    "Sorrow",
    "Fun",
)
"""VRM 0.x preset expressions understood on input (VRM 1.0 names are aliases of these)."""

# fmt: off
ARKIT_BLENDSHAPES: Final = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft",
    "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight",
    "jawForward", "jawLeft", "jawRight", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight",
    "noseSneerLeft", "noseSneerRight",
    "tongueOut",
)
# fmt: on
"""Apple ARKit's 52 face blendshapes; "Left"/"Right" are the person's own sides, as ours."""

# Extra VRM 1.0 expression with no VRM 0.x preset; understood on input only.
_SURPRISED: Final = "Surprised"

# --- the mapping ---------------------------------------------------------------------
#
# Derived quantities of the mouth (all in IPD, 0 at neutral):
#   opening o = lip_upper + lip_lower - (neutral sum)     > 0 open, < 0 lips pressed
#   curve   c = (lip_lower - lip_upper)/2 - (neutral)     > 0 corners up (smile), < 0 frown
#   width   w = mouth_width - neutral                     > 0 stretched, < 0 puckered
# so lip_upper = neutral + o/2 - c and lip_lower = neutral + o/2 + c.

_N_LID: Final = float(NEUTRAL[3])
_N_BROW: Final = float(NEUTRAL[5])
_N_WIDTH: Final = float(NEUTRAL[7])
_N_UPPER: Final = float(NEUTRAL[8])
_N_LOWER: Final = float(NEUTRAL[9])

FULL_SCALE: Final[Mapping[str, float]] = MappingProxyType(
    {
        "eye_wide": 0.18,  # eyelid opening (IPD) at eyeWide = 1 (blink = 1 is 0, neutral 0.11)
        "eye_squint": 0.04,  # eyelid narrowing (IPD) at eyeSquint = 1 (input only)
        "brow_up": 0.42,  # brow height (IPD) at browOuterUp = 1 (neutral 0.28)
        "brow_down": 0.18,  # brow height (IPD) at browDown = 1
        "mouth_open": 0.55,  # opening o (IPD) at jawOpen = 1 (or A + O + E = 1)
        "mouth_press": 0.08,  # closing -o (IPD) at mouthPress = 1
        "smile": 0.12,  # curve c (IPD) at mouthSmile = 1 (or Joy = 1)
        "frown": 0.08,  # curve -c (IPD) at mouthFrown = 1 (or Sorrow = 1)
        "stretch": 0.30,  # width w (IPD) at mouthStretch = 1 (or I + E = 1)
        "pucker": 0.30,  # width -w (IPD) at mouthPucker = 1 (or U + O = 1)
        "upper_up": 0.10,  # upper lip raise (IPD) at mouthUpperUp = 1 (input only)
        "lower_down": 0.10,  # lower lip drop (IPD) at mouthLowerDown = 1 (input only)
    }
)
"""Physical value (IPD) that a blendshape weight of 1 stands for; see docs/bridges.md."""

_SIDES: Final = (("Left", "_L", 3, 5), ("Right", "_R", 4, 6))  # ARKit side, VRM suffix, lid, brow
_LOW = np.array([p.low for p in PARAMETERS])
_HIGH = np.array([p.high for p in PARAMETERS])


def _clip01(value: float) -> float:
    return min(1.0, max(0.0, value))


def blendshapes_from_parameters(
    params: npt.ArrayLike, *, shapes: Iterable[str] = ("vrm", "arkit"), emotions: bool = False
) -> dict[str, float]:
    """Blendshape weights in [0, 1] for one frame's (10,) physical parameters.

    ``shapes`` picks the name sets (an iterable, or a comma-separated string): ``"vrm"``
    gives ``Blink_L Blink_R A I U E O`` (and ``Joy Sorrow Angry`` with ``emotions=True``:
    many VRM models close their eyes for Joy, so they are off by default); ``"arkit"``
    gives all 52 ARKit names, those we cannot drive at 0. NaN (an untracked frame) is
    refused: send nothing, or neutral, instead.
    """
    p = np.asarray(params, dtype=np.float64)
    if p.shape != (PARAM_COUNT,):
        raise ProtocolError(f"parameter vector has shape {p.shape}, expected ({PARAM_COUNT},)")
    if not np.isfinite(p).all():
        raise ProtocolError(
            "parameter vector holds NaN or infinity; an untracked frame has no blendshapes"
        )
    wanted = set(shapes.split(",") if isinstance(shapes, str) else shapes)
    unknown = wanted - {"vrm", "arkit"}
    if unknown:
        raise ProtocolError(f"unknown blendshape set(s) {sorted(unknown)}; known: vrm, arkit")
    f = FULL_SCALE
    blink = {}
    wide = {}
    up = {}
    down = {}
    for side, _, lid_i, brow_i in _SIDES:
        lid = float(p[lid_i])
        blink[side] = _clip01(1.0 - lid / _N_LID)
        wide[side] = _clip01((lid - _N_LID) / (f["eye_wide"] - _N_LID))
        brow = float(p[brow_i])
        up[side] = _clip01((brow - _N_BROW) / (f["brow_up"] - _N_BROW))
        down[side] = _clip01((_N_BROW - brow) / (_N_BROW - f["brow_down"]))
    opening = float(p[8] + p[9]) - (_N_UPPER + _N_LOWER)
    curve = float(p[9] - p[8]) / 2.0 - (_N_LOWER - _N_UPPER) / 2.0
    width = float(p[7]) - _N_WIDTH
    jaw = _clip01(opening / f["mouth_open"])
    press = _clip01(-opening / f["mouth_press"])
    smile = _clip01(curve / f["smile"])
    frown = _clip01(-curve / f["frown"])
    stretch = _clip01(width / f["stretch"])
    pucker = _clip01(-width / f["pucker"])

    out: dict[str, float] = {}
    if "vrm" in wanted:
        out["Blink_L"] = blink["Left"]
        out["Blink_R"] = blink["Right"]
        # Visemes from openness a, spread s and narrowing n (s * n == 0):
        # A + O + E = a, I + E = s, U + O = n; the five sum to at most 1.
        out["A"] = jaw * (1.0 - stretch - pucker)
        out["I"] = stretch * (1.0 - jaw)
        out["U"] = pucker * (1.0 - jaw)
        out["E"] = stretch * jaw
        out["O"] = pucker * jaw
        if emotions:
            out["Joy"] = smile
            out["Sorrow"] = frown
            out["Angry"] = (down["Left"] + down["Right"]) / 2.0
    if "arkit" in wanted:
        arkit = dict.fromkeys(ARKIT_BLENDSHAPES, 0.0)
        for side in ("Left", "Right"):
            arkit["eyeBlink" + side] = blink[side]
            arkit["eyeWide" + side] = wide[side]
            arkit["browOuterUp" + side] = up[side]
            arkit["browDown" + side] = down[side]
            arkit["mouthSmile" + side] = smile
            arkit["mouthFrown" + side] = frown
            arkit["mouthStretch" + side] = stretch
            arkit["mouthPress" + side] = press
        # The shared part of the two raises: max(outer, inner) gives each side back.
        arkit["browInnerUp"] = min(up["Left"], up["Right"])
        arkit["jawOpen"] = jaw
        arkit["mouthPucker"] = pucker
        arkit["mouthFunnel"] = pucker * jaw  # rounded and open; never above pucker
        out.update(arkit)
    return out


def _canonical_table() -> dict[str, str]:
    """Lower-cased, underscore-free spelling -> canonical name, with VRM 1.0 and L/R aliases."""
    table: dict[str, str] = {}

    def add(alias: str, name: str) -> None:
        table[alias.lower().replace("_", "")] = name

    for name in (
        *VRM_PRESETS,
        _SURPRISED,
        "Neutral",
        "LookUp",
        "LookDown",
        "LookLeft",
        "LookRight",
    ):
        add(name, name)
    for alias, name in (
        ("aa", "A"),
        ("ih", "I"),
        ("ou", "U"),
        ("ee", "E"),
        ("oh", "O"),
        ("blinkLeft", "Blink_L"),
        ("blinkRight", "Blink_R"),
        ("happy", "Joy"),
        ("sad", "Sorrow"),
        ("relaxed", "Fun"),
    ):
        add(alias, name)
    for name in ARKIT_BLENDSHAPES:
        add(name, name)
        if name.endswith("Left"):
            add(name[:-4] + "_L", name)
        elif name.endswith("Right"):
            add(name[:-5] + "_R", name)
    return table


_CANONICAL: Final = _canonical_table()
_ARKIT_EYES: Final = frozenset(
    n for n in ARKIT_BLENDSHAPES if n.startswith("eye") and "Look" not in n
)
_ARKIT_BROWS: Final = frozenset(n for n in ARKIT_BLENDSHAPES if n.startswith("brow"))
_ARKIT_MOUTH: Final = frozenset(
    n
    for n in ARKIT_BLENDSHAPES
    if n.startswith(("mouth", "jaw")) and n not in ("jawForward", "jawLeft", "jawRight")
)


def canonical_blendshape(name: str) -> str | None:
    """The canonical VRM 0.x / ARKit spelling of a received blendshape name, or None.

    Matching ignores case and underscores (receivers such as EVMC4U lower-case names) and
    knows the VRM 1.0 names (``aa``, ``blinkLeft``, ``happy``, ...) and ``eyeBlink_L``-style
    ARKit spellings.
    """
    return _CANONICAL.get(name.lower().replace("_", ""))


def parameters_from_blendshapes(
    values: Mapping[str, float], head_rotation: Sequence[float] | None = None
) -> FloatArray:
    """Our (10,) physical parameters from blendshape weights (the inverse of the above).

    ``values`` maps canonical names (see :func:`canonical_blendshape`) to weights; weights
    are clipped to [0, 1] and a missing name counts as 0. Each face region is read from
    ARKit names when any of that region's ARKit names is present, else from the VRM
    presets. ``head_rotation`` is the ``Head`` bone's local quaternion (x, y, z, w); its
    twist about the view axis becomes ``angle``. ``pupil_x``/``pupil_y`` are always neutral.
    The result is clipped to each parameter's range.
    """
    f = FULL_SCALE

    def v(name: str) -> float:
        return _clip01(float(values.get(name, 0.0)))

    def mean(*names: str) -> float:
        return sum(v(n) for n in names) / len(names)

    p = NEUTRAL.copy()
    arkit_eyes = any(n in values for n in _ARKIT_EYES)
    arkit_brows = any(n in values for n in _ARKIT_BROWS)
    arkit_mouth = any(n in values for n in _ARKIT_MOUTH)
    surprised = v(_SURPRISED)
    for side, suffix, lid_i, brow_i in _SIDES:
        if arkit_eyes:
            blink, wide, squint = v("eyeBlink" + side), v("eyeWide" + side), v("eyeSquint" + side)
        else:
            blink, wide, squint = max(v("Blink" + suffix), v("Blink")), surprised, 0.0
        p[lid_i] = (
            _N_LID * (1.0 - blink) + wide * (f["eye_wide"] - _N_LID) - squint * f["eye_squint"]
        )
        if arkit_brows:
            up, down = max(v("browOuterUp" + side), v("browInnerUp")), v("browDown" + side)
        else:
            up, down = _clip01(surprised + 0.5 * v("Sorrow")), v("Angry")
        p[brow_i] = _N_BROW + up * (f["brow_up"] - _N_BROW) - down * (_N_BROW - f["brow_down"])

    upper_extra = lower_extra = 0.0
    if arkit_mouth:
        jaw = _clip01(v("jawOpen") - v("mouthClose"))
        opening = (
            jaw * f["mouth_open"] - mean("mouthPressLeft", "mouthPressRight") * f["mouth_press"]
        )
        curve = (
            mean("mouthSmileLeft", "mouthSmileRight") * f["smile"]
            - mean("mouthFrownLeft", "mouthFrownRight") * f["frown"]
        )
        width = (
            mean("mouthStretchLeft", "mouthStretchRight") * f["stretch"]
            - max(v("mouthPucker"), v("mouthFunnel")) * f["pucker"]
        )
        upper_extra = mean("mouthUpperUpLeft", "mouthUpperUpRight") * f["upper_up"]
        lower_extra = mean("mouthLowerDownLeft", "mouthLowerDownRight") * f["lower_down"]
    else:
        openness = _clip01(v("A") + v("O") + v("E"))
        spread = _clip01(v("I") + v("E"))
        narrow = _clip01(v("U") + v("O"))
        opening = openness * f["mouth_open"]
        width = spread * f["stretch"] - narrow * f["pucker"]
        curve = (v("Joy") + 0.5 * v("Fun")) * f["smile"] - (v("Sorrow") + 0.5 * v("Angry")) * f[
            "frown"
        ]
    p[7] = _N_WIDTH + width
    p[8] = _N_UPPER + opening / 2.0 - curve + upper_extra
    p[9] = _N_LOWER + opening / 2.0 + curve + lower_extra

    if head_rotation is not None:
        _, _, qz, qw = (float(x) for x in head_rotation)
        if qz != 0.0 or qw != 0.0:
            twist = 2.0 * math.atan2(qz, qw)
            twist = math.remainder(twist, 2.0 * math.pi)
            p[2] = -twist  # Unity +z rotation turns the avatar clockwise as the viewer sees it
    return np.clip(p, _LOW, _HIGH)
