"""Training points of annotated drawings (docs/annotate.md, "Training points"): the
bundled sets' values by drawing name, else measured from the ink relative to the
reference drawing (the eyes' openings and brows, the mouth's width, top and bottom).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from inkface.authoring._annotate_drawings import Picture, bounding_box, reference_index
from inkface.authoring._annotate_ink import ink_mask

NAMED_TRAINING: dict[str, dict[str, tuple[float, ...]]] = {
    # the bundled sets' drawings (artsets/draw/faces.py: EYES, MOUTHS), by name:
    # eyes: eyelid left, right, brow left, right (IPD); mouths: width, upper, lower (IPD)
    "eyes": {
        "neutral": (0.11, 0.11, 0.28, 0.28),
        "closed": (0.015, 0.015, 0.26, 0.26),
        "wide": (0.17, 0.17, 0.40, 0.40),
        "angry": (0.06, 0.06, 0.20, 0.20),
    },
    "mouths": {
        "neutral": (0.82, 0.10, 0.15),
        "smile": (1.04, 0.02, 0.24),
        "open": (0.80, 0.14, 0.45),
        "wide": (0.94, 0.19, 0.70),
        "o": (0.52, 0.20, 0.42),
        "frown": (0.80, 0.18, 0.06),
    },
}


@dataclass(frozen=True)
class EyeMeasure:
    """One eye of an eyes drawing, region pixels: centre, opening height, brow height."""

    centre: tuple[float, float]
    opening: float
    brow: float | None  # y of the brow's centre line, or None without a brow


def split_column(mask: npt.NDArray[np.bool_]) -> int | None:
    """The x (region pixels) of the widest ink-free band between the two eyes, when it is a
    clear gap (at least 6 % of the width, in the middle half); else None."""
    width = mask.shape[1]
    empty = np.asarray(~mask.any(axis=0), dtype=bool)
    best: tuple[int, int] | None = None
    start = None
    for x in range(width + 1):
        if x < width and empty[x]:
            start = x if start is None else start
            continue
        if start is not None:
            if best is None or x - start > best[1] - best[0]:
                best = (start, x)
            start = None
    if best is None:
        return None
    a, b = best
    middle = (a + b) // 2
    if b - a >= 0.06 * width and 0.25 * width <= middle <= 0.75 * width:
        return middle
    return None


def measure_eyes(mask: npt.NDArray[np.bool_]) -> list[EyeMeasure]:
    """The two eyes (viewer's left first) of an eyes drawing's ink."""
    width = mask.shape[1]
    cut = split_column(mask) or width // 2
    return [_measure_eye(mask[:, a:b], a) for a, b in ((0, cut), (cut, width))]


def _row_groups(rows: npt.NDArray[np.bool_], gap: int = 3) -> list[tuple[int, int]]:
    groups: list[tuple[int, int]] = []
    for r in np.flatnonzero(rows):
        if groups and r - groups[-1][1] <= gap:
            groups[-1] = (groups[-1][0], int(r))
        else:
            groups.append((int(r), int(r)))
    return groups


def _measure_eye(half: npt.NDArray[np.bool_], offset: int) -> EyeMeasure:
    cols = np.flatnonzero(half.any(axis=0))
    if not cols.size:
        return EyeMeasure((offset + half.shape[1] / 2, half.shape[0] / 2), 0.0, None)
    middle = float(np.median(np.nonzero(half)[1]))
    band = half[
        :, max(int(middle - 0.15 * half.shape[1]), 0) : int(middle + 0.15 * half.shape[1]) + 1
    ]
    groups = _row_groups(np.asarray(band.any(axis=1), dtype=bool))
    eye = groups[-1]
    brow = groups[-2] if len(groups) > 1 else None
    rows_in = half[eye[0] : eye[1] + 1]
    xs = np.nonzero(rows_in)[1]
    centre = (offset + float((xs.min() + xs.max() + 1) / 2), (eye[0] + eye[1] + 1) / 2)
    return EyeMeasure(
        centre, float(eye[1] - eye[0] + 1), None if brow is None else (brow[0] + brow[1] + 1) / 2
    )


@dataclass(frozen=True)
class MouthMeasure:
    """A mouth drawing's ink, region pixels: width, top and bottom."""

    width: float
    top: float
    bottom: float


def measure_mouth(mask: npt.NDArray[np.bool_]) -> MouthMeasure:
    box = bounding_box(mask)
    if box is None:
        return MouthMeasure(0.0, 0.0, 0.0)
    x, y, w, h = box
    return MouthMeasure(float(w), float(y), float(y + h))


def training_points(
    part: str, pictures: tuple[Picture, ...], images: list[npt.NDArray[np.uint8]], ipd: float
) -> tuple[list[tuple[float, ...]], list[str]]:
    """Each drawing's training point and where it came from ("named" or "measured").

    Named: the bundled sets' values for their drawing names (``NAMED_TRAINING``).
    Measured: relative to the reference drawing (its named values, else the neutral ones),
    eyes: the lid opening scaled by the eye's ink height, the brow moved by its ink's
    rise (IPD); mouths: the width scaled by the ink's width, upper and lower moved by the
    ink's top and bottom (IPD).
    """
    table = NAMED_TRAINING[part]
    reference = reference_index(pictures)
    ref_name = pictures[reference].name.lower()
    base = table.get(ref_name, table["neutral"])
    masks = [ink_mask(image) for image in images]
    out: list[tuple[float, ...]] = []
    how: list[str] = []
    for picture, mask in zip(pictures, masks, strict=True):
        named = table.get(picture.name.lower())
        if named is not None:
            out.append(named)
            how.append("named")
            continue
        if part == "eyes":
            out.append(measured_eyes(base, measure_eyes(masks[reference]), measure_eyes(mask), ipd))
        else:
            out.append(
                measured_mouth(base, measure_mouth(masks[reference]), measure_mouth(mask), ipd)
            )
        how.append("measured")
    return out, how


def measured_eyes(
    base: tuple[float, ...], ref: list[EyeMeasure], eyes: list[EyeMeasure], ipd: float
) -> tuple[float, ...]:
    lids, brows = [], []
    # viewer's left eye is the subject's right: training is (lid L, lid R, brow L, brow R)
    # of the subject, i.e. the viewer's right eye first
    for k, side in enumerate((1, 0)):
        r, e = ref[side], eyes[side]
        lid = base[k] * e.opening / r.opening if r.opening > 0 else base[k]
        lids.append(round(max(lid, 0.0), 3))
        rise = (r.brow - e.brow) / ipd if r.brow is not None and e.brow is not None else 0.0
        brows.append(round(max(base[2 + k] + rise, 0.0), 3))
    return (*lids, *brows)


def measured_mouth(
    base: tuple[float, ...], ref: MouthMeasure, mouth: MouthMeasure, ipd: float
) -> tuple[float, ...]:
    width = base[0] * mouth.width / ref.width if ref.width > 0 else base[0]
    upper = base[1] + (ref.top - mouth.top) / ipd
    lower = base[2] + (mouth.bottom - ref.bottom) / ipd
    return (round(width, 3), round(max(upper, 0.0), 3), round(max(lower, 0.0), 3))
