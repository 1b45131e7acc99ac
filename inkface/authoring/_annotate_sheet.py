"""The check sheet of an annotated set (docs/annotate.md, "The check sheet"): every
drawing twice its size with its lines drawn and numbered, and each part's in-betweens.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from inkface.authoring import preview
from inkface.authoring._annotate_plan import Plan
from inkface.receiver.artset import ArtSet


def check_sheet(plan: Plan, artset: ArtSet, grid: tuple[int, int]) -> npt.NDArray[np.uint8]:
    """(H, W, 3) RGB: every drawing (twice its size) with its lines drawn and numbered, and
    each part's in-between grid (``preview.inbetween_grid``)."""
    blocks = [
        preview.text_block(f"{plan.name}: proposed control lines (annotate)", 3),
        preview.text_block(
            "one colour and number per line: the same number must sit on the same feature "
            "in every drawing of a part",
            2,
        ),
    ]
    for part in artset.drawn_parts:
        blocks.append(
            preview.text_block(
                f"{part.name}: {len(part.drawings)} drawings, {part.lines.shape[1]} lines", 2
            )
        )
        tiles = [preview.labelled(_numbered_tile(d.image, d.lines), d.name) for d in part.drawings]
        blocks.append(preview.row(tiles))
    for part in artset.parts:
        blocks.append(preview.text_block(f"{part.name}: in-betweens across the PCA plane", 2))
        blocks.append(preview.inbetween_grid(part, grid))
    return preview.to_uint8(preview.stack(blocks))


def _numbered_tile(
    image: npt.NDArray[np.uint8], lines: npt.NDArray[np.float32], scale: int = 2
) -> npt.NDArray[np.float32]:
    tile = preview.over_colour(
        image.astype(np.float32) / 255.0, (1.0, 1.0, 1.0), premultiplied=False
    )
    tile = preview.resize(tile, tile.shape[0] * scale)
    scaled = np.asarray(lines, np.float64) * scale
    preview.draw_lines(tile, scaled)
    for n, (p, q) in enumerate(scaled):
        label = preview.text_block(str(n), 1, colour=preview.line_colour(n, len(scaled)))
        x, y = int((p[0] + q[0]) / 2) + 2, int((p[1] + q[1]) / 2) + 2
        h, w = label.shape[:2]
        if x >= 0 and x + w <= tile.shape[1] and y >= 0 and y + h <= tile.shape[0]:
            tile[y : y + h, x : x + w] = label
    return tile
