"""Writes head_mask.png: the feathered eye and mouth holes for the third-party Matt head.

    python tests/data/thirdparty_artset/make_mask.py

The Rhubarb "Matt" head (shared/data/art/rhubarb_spine_matt/head.png) was drawn to have
mouths pasted *on top*; an inkface head goes on top of its parts, so it needs holes over
the eye and mouth regions. This mask (canvas-sized, grey: 255 = keep the head, 0 = see
through) is multiplied into the head's alpha at load (``mask`` in artset.toml). It uses
the same rounded-rectangle smooth-step holes as the bundled sets (artsets/draw/faces.py).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import cv2
import numpy as np

from inkface.artsets.draw import Layout, cut_holes

HERE = Path(__file__).resolve().parent


def main() -> None:
    manifest = tomllib.loads((HERE / "artset.toml").read_text(encoding="utf-8"))
    width, height = manifest["meta"]["canvas"]
    layout = Layout(
        canvas=(width, height),
        eyes=tuple(manifest["layout"]["eyes"]),
        mouth=tuple(manifest["layout"]["mouth"]),
        feather=14.0,
    )
    opaque = np.full((height, width, 4), 255, np.uint8)
    mask = cut_holes(opaque, layout)[..., 3]
    ok, png = cv2.imencode(".png", mask, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    assert ok
    (HERE / "head_mask.png").write_bytes(png.tobytes())


if __name__ == "__main__":
    main()
