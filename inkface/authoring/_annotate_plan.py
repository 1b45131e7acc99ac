"""The plan of an annotated set: regions, training points, the split of the eyes and
every part's proposed lines (``plan_set``; no files written).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from inkface.authoring._annotate_drawings import (
    PARTS,
    Box,
    Drawings,
    Picture,
    find_region,
    part_images,
    reference_index,
)
from inkface.authoring._annotate_ink import ink_mask
from inkface.authoring._annotate_lines import MAX_PROPOSED
from inkface.authoring._annotate_score import DENSE_CANDIDATES, Proposal, dense_judge, propose_lines
from inkface.authoring._annotate_training import measure_eyes, split_column, training_points

# -- the plan: everything the manifest says ---------------------------------------------------


@dataclass(frozen=True)
class PartPlan:
    """One part as annotate proposes it."""

    name: str  # "eyes" | "mouths"
    region: Box
    pictures: tuple[Picture, ...]
    images: tuple[npt.NDArray[np.uint8], ...]  # region-sized
    training: tuple[tuple[float, ...], ...]
    training_from: tuple[str, ...]  # "named" | "measured", per drawing
    proposal: Proposal
    reference: int


@dataclass(frozen=True)
class Plan:
    """The whole proposed set."""

    name: str
    canvas: tuple[int, int]
    pupil_midpoint: tuple[float, float]
    neutral_pupil: tuple[float, float]
    split_eyes: int | None  # x in eyes-region pixels
    heads: tuple[Picture, ...]
    parts: tuple[PartPlan, ...]


def plan_set(
    drawings: Drawings,
    name: str,
    *,
    pupil_midpoint: tuple[float, float] | None = None,
    neutral_pupil: tuple[float, float] = (0.5, 0.45),
    split: str | int = "auto",
    budget: int = MAX_PROPOSED,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
) -> Plan:
    """Regions, training points and control lines for ``drawings`` (no files written).
    ``top``: line candidates judged by the dense step per part (``dense_judge``; 0: the
    quick choice by the lines alone); ``split``: "auto", "yes", "no" or the x to split
    the eyes at (``_split_of``); a split's sides choose their lines apart."""
    canvas = drawings.canvas
    regions = {part: find_region(drawings.parts[part], canvas, part) for part in PARTS}
    images = {part: part_images(drawings.parts[part], regions[part]) for part in PARTS}
    eye_ref = reference_index(drawings.parts["eyes"])
    eyes_mask = ink_mask(images["eyes"][eye_ref])
    left, right = measure_eyes(eyes_mask)
    ipd = math.dist(left.centre, right.centre) or 0.24 * canvas[0]
    ex, ey = regions["eyes"][:2]
    measured_mid = (
        ex + (left.centre[0] + right.centre[0]) / 2,
        ey + (left.centre[1] + right.centre[1]) / 2,
    )
    split_at = _split_of(images["eyes"], split)
    parts = []
    for part in PARTS:
        pictures = drawings.parts[part]
        training, how = training_points(part, pictures, images[part], ipd)
        reference = reference_index(pictures)
        cut = split_at if part == "eyes" else None
        judge = dense_judge(part, regions[part], images[part], training, cut) if top > 0 else None

        def told(message: str, part: str = part) -> None:
            if progress is not None:
                progress(f"{name} {part}: {message}")

        edges = part == "mouths"  # one feature: its ink's edges are the lips'
        proposal = propose_lines(images[part], reference, budget, cut, judge, top, told, edges)
        parts.append(
            PartPlan(
                part,
                regions[part],
                pictures,
                tuple(images[part]),
                tuple(training),
                tuple(how),
                proposal,
                reference,
            )
        )
    return Plan(
        name=name,
        canvas=canvas,
        pupil_midpoint=pupil_midpoint or (round(measured_mid[0], 1), round(measured_mid[1], 1)),
        neutral_pupil=neutral_pupil,
        split_eyes=split_at,
        heads=drawings.heads,
        parts=tuple(parts),
    )


def _split_of(images: list[npt.NDArray[np.uint8]], split: str | int) -> int | None:
    """``split_eyes``'s x: "auto" when every eyes drawing has a clear gap between the
    eyes (``split_column``), "yes" the middle (or the gap), "no" None; an int: that x."""
    if isinstance(split, int):
        return split
    if split == "no":
        return None
    columns = [split_column(ink_mask(image)) for image in images]
    union = np.zeros(images[0].shape[:2], dtype=bool)
    for image in images:
        union |= ink_mask(image)
    common = split_column(union)
    if split == "yes":
        return common if common is not None else images[0].shape[1] // 2
    return common if all(c is not None for c in columns) else None
