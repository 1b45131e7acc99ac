"""A third-party art set: drawings nobody here made, annotated in tests/data.

The manifest (tests/data/thirdparty_artset/artset.toml) annotates the MIT-licensed
"Matt" head and mouths of Rhubarb Lip Sync in ../shared/data/art/rhubarb_spine_matt; its
image paths go through ${INKFACE_SHARED_DATA}, which the test points at the shared data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from inkface.protocol import NEUTRAL
from inkface.receiver.artset import load_artset, validate_artset
from inkface.receiver.reference import compose_canvas, render_reference

SET = Path(__file__).resolve().parents[1] / "data" / "thirdparty_artset"
SKIN = np.array([254, 218, 181])


@pytest.fixture()
def matt(shared_data: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    if not (shared_data / "art" / "rhubarb_spine_matt" / "head.png").is_file():
        pytest.skip("shared/data/art/rhubarb_spine_matt is missing")
    monkeypatch.setenv("INKFACE_SHARED_DATA", str(shared_data))
    return SET


def test_thirdparty_set_validates(matt: Path) -> None:
    problems = validate_artset(matt)
    errors = [p for p in problems if p.severity == "error"]
    assert errors == [], "\n".join(map(str, problems))
    artset = load_artset(matt)
    assert artset.meta.canvas == (795, 908)
    assert len(artset.heads) == 1
    assert [d.name for d in artset.mouths.drawings] == [
        "A_closed",
        "B_teeth",
        "C_open",
        "D_wide",
        "E_round",
        "F_pucker",
    ]
    assert len(artset.eyes.drawings) == 3
    # the mask cut a hole over the mouth region; the filled mouths are opaque on skin
    head = artset.heads[0].image
    r = artset.layout.mouth
    assert head[r.y + r.height // 2, r.x + r.width // 2, 3] == 0
    for drawing in artset.mouths.drawings:
        assert drawing.image[..., 3].min() == 255
        assert np.abs(drawing.image[2, 2, :3].astype(int) - SKIN).max() <= 1
        assert drawing.image[..., :3].min() < 40  # the black mouth is there


def test_thirdparty_set_renders(matt: Path) -> None:
    artset = load_artset(matt)
    closed = NEUTRAL.copy()
    closed[7:10] = (0.80, 0.08, 0.12)
    wide = NEUTRAL.copy()
    wide[7:10] = (0.88, 0.20, 0.65)
    canvas_closed = compose_canvas(artset, closed)
    canvas_wide = compose_canvas(artset, wide)
    r = artset.layout.mouth
    mouth_closed = canvas_closed[r.y : r.y + r.height, r.x : r.x + r.width, :3]
    mouth_wide = canvas_wide[r.y : r.y + r.height, r.x : r.x + r.width, :3]
    # the wide-open mouth is mostly dark where the closed one is skin
    dark_closed = float((mouth_closed.mean(axis=2) < 0.3).mean())
    dark_wide = float((mouth_wide.mean(axis=2) < 0.3).mean())
    assert dark_wide > dark_closed + 0.1
    # no seam: just inside the region's border the canvas is the head's skin
    border = canvas_closed[r.y + 2, r.x + 2 : r.x + r.width - 2, :3] * 255
    assert np.abs(border - SKIN).max() <= 2
    frame = render_reference(artset, wide, size=(320, 240))
    assert frame.shape == (240, 320, 4)
    skin_pixels = np.all(np.abs(frame[..., :3].astype(int) - SKIN) <= 3, axis=2)
    assert skin_pixels.mean() > 0.1


def test_unset_variable_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("INKFACE_SHARED_DATA", raising=False)
    problems = [p for p in validate_artset(SET) if p.severity == "error"]
    assert problems
    assert any("INKFACE_SHARED_DATA" in str(p) for p in problems)
