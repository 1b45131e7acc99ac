"""The exact (per-pixel Beier–Neely) path works a block of rows at a time (issue 22):
the same pixels as one call over the whole part, and bounded memory for a big part."""

from __future__ import annotations

import resource
import subprocess
import sys

import numpy as np
import pytest

from inkface.receiver import reference
from inkface.receiver.artset import ArtSet
from inkface.receiver.mapping import Blend
from inkface.receiver.warp import beier_neely


def _middle_blend(count: int) -> Blend:
    weights = np.zeros(3)
    weights[:2] = 0.5
    return Blend(np.array([0, 1, 2]) % count, weights, False)


def test_blocks_give_the_pixels_of_one_call(
    tiny_artset: ArtSet, monkeypatch: pytest.MonkeyPatch
) -> None:
    part = tiny_artset.mouths
    width, height = part.size
    centres = reference.pixel_centres(width, height)
    whole = beier_neely(centres.reshape(-1, 2), part.lines[1], part.lines[0])
    monkeypatch.setattr(reference, "_EXACT_BLOCK_VALUES", 3 * width * len(part.lines[0]))
    blocks = reference._exact_source(centres, part.lines[1], part.lines[0])
    np.testing.assert_array_equal(blocks.reshape(-1, 2), whole)
    image = reference.render_part(part, _middle_blend(len(part.drawings)), "exact")
    assert image.shape == (height, width, 4) and np.isfinite(image).all()


_BIG_PART = """
import numpy as np
from inkface.receiver import reference
lines = np.random.default_rng(1).uniform(0, 1024, (64, 2, 2))
centres = reference.pixel_centres(1024, 768)
source = reference._exact_source(centres, lines, lines[::-1])
assert source.shape == (768, 1024, 2) and np.isfinite(source).all()
"""


def test_a_big_part_stays_within_a_memory_limit() -> None:
    """1024 x 768 pixels x 64 lines: one call would need ~3 GiB of temporaries; the
    blocks run under a 1 GiB address-space limit."""
    limit = 1024 * 2**20

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    result = subprocess.run(
        [sys.executable, "-c", _BIG_PART], preexec_fn=cap, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr[-2000:]
