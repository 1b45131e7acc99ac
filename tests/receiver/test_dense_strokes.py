"""Dense correspondence draws one stroke, not two: misaligned strokes that the control
lines don't mark meet in the in-between (issue 21's extra ink), at every alpha."""

from __future__ import annotations

from functools import cache

import numpy as np

from inkface.authoring.correspondence import extra_ink, part_flows
from inkface.receiver.artset import Drawing, Part, Region
from inkface.receiver.mapping import Blend, PartMapping
from inkface.receiver.reference import premultiply, render_part
from inkface.receiver.warp import WarpTables

_SIZE = (80, 48)


def _arc_drawing(name: str, lift: float, bend: float) -> Drawing:
    """A dark arc (a mouth's line) across the drawing, ``lift`` pixels up at its ends and
    ``bend`` pixels more at its middle, on off-white paper; one fixed control line only."""
    width, height = _SIZE
    gy, gx = np.mgrid[0:height, 0:width] + 0.5
    across = (gx - width / 2) / (width / 2 - 12)
    curve = height / 2 - lift - bend * (1 - across**2)
    stroke = (np.abs(gy - curve) < 2.0) & (np.abs(across) <= 1)
    image = np.full((height, width, 4), 250, dtype=np.uint8)
    image[stroke, :3] = 20
    lines = np.array([[[4.0, 4.0], [width - 4.0, 4.0]]], dtype=np.float32)
    return Drawing(name, image, lines, np.array([0.0, 0.0, lift]))


def _pair() -> Part:
    drawings = (_arc_drawing("flat", 0.0, 0.0), _arc_drawing("smile", 6.0, -8.0))
    mapping = PartMapping(np.stack([d.training for d in drawings]), log_warnings=False)
    return Part("mouths", Region(0, 0, *_SIZE), drawings, mapping)


@cache
def _flows() -> np.ndarray:
    return part_flows(_pair())


def _extra_ink_between(part: Part, tables: WarpTables, alpha: float) -> float:
    blend = Blend(np.array([0, 1, 1]), np.array([1 - alpha, alpha, 0.0]), outside=False)
    middle = render_part(part, blend, "tables", tables)  # the "ink" blend, as drawn
    ends = [premultiply(d.image).astype(np.float32) / 255 for d in part.drawings]
    return extra_ink(middle, ends, (1 - alpha, alpha))


def test_a_misaligned_pair_of_strokes_comes_out_single() -> None:
    part = _pair()
    lines_only = WarpTables.from_lines(part.lines, part.size, alphas=5, cache=False)
    flows = _flows()
    dense = WarpTables.from_lines(part.lines, part.size, alphas=5, cache=False, flows=flows)
    for alpha in (0.25, 0.5, 0.75):
        doubled = _extra_ink_between(part, lines_only, alpha)
        single = _extra_ink_between(part, dense, alpha)
        assert doubled > 0.4, (alpha, doubled)  # two strokes, each at full strength
        assert single < 0.25 and single < doubled / 2, (alpha, single, doubled)


def test_the_refined_map_still_carries_each_end_onto_the_other() -> None:
    part = _pair()
    flows = _flows()
    tables = WarpTables.from_lines(part.lines, part.size, alphas=5, cache=False, flows=flows)
    for alpha, drawing in ((0.0, part.drawings[0]), (1.0, part.drawings[1])):
        blend = Blend(np.array([0, 1, 1]), np.array([1 - alpha, alpha, 0.0]), outside=False)
        drawn = render_part(part, blend, "tables", tables)
        want = premultiply(drawing.image).astype(np.float32) / 255
        assert float(np.abs(drawn - want).mean()) < 2 / 255
