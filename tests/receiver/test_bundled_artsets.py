"""The bundled art sets (artsets/<name>/, drawn by inkface.artsets.draw) and the preview sheet."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from inkface.artsets import draw
from inkface.cli import main
from inkface.receiver.artset import installed_artsets, installed_root, load_artset, validate_artset
from inkface.receiver.images import read_png
from inkface.receiver.reference import compose_canvas, render_reference

BUNDLED = ("ink", "wavy", "blue", "monster", "sketch")
EYES = ("neutral", "closed", "wide", "angry")
MOUTHS = ("neutral", "smile", "open", "wide", "o", "frown")


def test_at_least_four_styles_are_installed() -> None:
    installed = installed_artsets()
    assert set(BUNDLED) <= set(installed)
    assert set(draw.STYLES) == set(BUNDLED)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_set_is_perfect(name: str) -> None:
    """No errors and no warnings, the paper's drawing counts, expressions by name."""
    problems = validate_artset(name)
    assert problems == [], "\n".join(map(str, problems))
    artset = load_artset(name)
    assert artset.name == name
    assert len(artset.heads) == draw.STYLES[name].heads  # sketch: 3, for its line boil
    assert tuple(d.name for d in artset.eyes.drawings) == EYES
    assert tuple(d.name for d in artset.mouths.drawings) == MOUTHS
    assert artset.eyes.mapping.mode == "delaunay"
    assert artset.mouths.mapping.mode == "delaunay"


@pytest.mark.parametrize("name", BUNDLED)
def test_training_points_mean_the_expressions(name: str) -> None:
    artset = load_artset(name)
    eyes = {d.name: d.training for d in artset.eyes.drawings}
    assert eyes["closed"][0] < 0.03 and eyes["closed"][1] < 0.03
    assert eyes["wide"][0] > eyes["neutral"][0] > eyes["angry"][0] > eyes["closed"][0]
    assert eyes["wide"][2] > eyes["neutral"][2] > eyes["angry"][2]
    mouths = {d.name: d.training for d in artset.mouths.drawings}
    width, upper, lower = 0, 1, 2
    assert mouths["smile"][width] > mouths["neutral"][width] > mouths["o"][width]
    assert mouths["wide"][lower] > mouths["open"][lower] > mouths["neutral"][lower]
    # corners up in a smile (lips below the corners' midpoint), down in a frown
    assert (
        mouths["smile"][lower] - mouths["smile"][upper]
        > mouths["neutral"][lower] - mouths["neutral"][upper]
    )
    assert mouths["frown"][lower] - mouths["frown"][upper] < 0


@pytest.mark.parametrize("name", BUNDLED)
def test_parts_are_opaque_and_match_the_head_without_seams(name: str) -> None:
    artset = load_artset(name)
    for head in artset.heads:
        for part in artset.drawn_parts:  # a split set's eyes as drawn, both eyes
            r = part.region
            alpha = head.image[..., 3]
            centre = alpha[r.y + r.height // 2, r.x + r.width // 2]
            assert centre == 0, (
                f"{head.name}: not see-through in the middle of the {part.name} region"
            )
            # just outside the region the head is opaque again
            ring = np.concatenate(
                [
                    alpha[r.y - 2, r.x : r.x + r.width],
                    alpha[r.y + r.height + 1, r.x : r.x + r.width],
                ]
            )
            assert ring.min() == 255
            for drawing in part.drawings:
                assert drawing.image[..., 3].min() == 255, (
                    f"{part.name} {drawing.name!r} is not opaque"
                )
                # the drawing's border is the skin/paper the head has at the same place
                for c, rr in (
                    (1, 1),
                    (r.width - 2, 1),
                    (1, r.height - 2),
                    (r.width - 2, r.height - 2),
                ):
                    under = drawing.image[rr, c, :3].astype(int)
                    above = head.image[r.y + rr, r.x + c, :3].astype(int)
                    assert np.abs(under - above).max() <= 1, (
                        head.name,
                        part.name,
                        drawing.name,
                        (c, rr),
                    )


@pytest.mark.parametrize("name", BUNDLED)
def test_control_lines_sit_on_drawn_strokes(name: str) -> None:
    """The upper eyelids and the upper edge of the mouth opening are stroked in every
    style: the points where their control lines join (the curves' inner vertices; the
    ends may be drawn short on purpose) have dark ink within 3 px (the loosest brush
    wanders that far)."""
    artset = load_artset(name)
    # eyes: lines 0-2 and 7-9 run along the upper lids; mouths: 3-5 along the opening's top
    checks = ((artset.eyes, (0, 1, 7, 8)), (artset.mouths, (3, 4)))
    if name == "monster":  # its upper fangs hang over the opening's top at those points
        checks = checks[:1]
    for part, indices in checks:
        for drawing in part.drawings:
            grey = drawing.image[..., :3].astype(float).mean(axis=2)
            skin = float(np.median(grey))
            for index in indices:
                for x, y in drawing.lines[index][1:]:
                    c, r = int(x), int(y)
                    window = grey[max(r - 3, 0) : r + 4, max(c - 3, 0) : c + 4]
                    assert window.min() < 0.6 * skin, (part.name, drawing.name, index, (x, y))


@pytest.mark.parametrize("name", ["monster", "sketch"])
def test_draw_regenerates_byte_identically(tmp_path: Path, name: str) -> None:
    """Redrawing a set gives the committed files byte for byte (two sets, to stay fast:
    one of the template face, and sketch, whose own strokes and paper grain differ)."""
    written = draw.build_set(draw.STYLES[name], tmp_path / name)
    committed = installed_root() / name
    assert sorted(p.name for p in written) == sorted(
        p.name for p in committed.iterdir() if p.is_file() and p.name != "correspondence.npz"
    )
    for path in written:
        reference = committed / path.name
        if path.suffix == ".png":
            assert np.array_equal(read_png(path), read_png(reference)), (
                f"{path.name}: pixels differ"
            )
        assert path.read_bytes() == reference.read_bytes(), f"{path.name}: bytes differ"


def test_bundled_sets_stay_small() -> None:
    total = sum(
        p.stat().st_size
        for p in installed_root().rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    )
    assert total < 2_500_000


def test_neutral_face_renders_and_shows_the_features() -> None:
    artset = load_artset("ink")
    neutral = np.full(10, np.nan)
    canvas = compose_canvas(artset, neutral)
    assert canvas.shape == (512, 512, 4)
    frame = render_reference(artset, neutral, size=(320, 240))
    assert frame.shape == (240, 320, 4)
    # dark eye and mouth strokes show through the head's holes
    eyes = artset.layout.eyes
    region = canvas[eyes.y : eyes.y + eyes.height, eyes.x : eyes.x + eyes.width, :3]
    assert region.min() < 0.2


def test_preview_writes_a_contact_sheet(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sheet.png"
    assert main(["artset", "preview", "wavy", "-o", str(out), "--grid", "3x2"]) == 0
    sheet = read_png(out)
    assert sheet.shape[0] > 600 and sheet.shape[1] > 600
    assert "contact sheet of 'wavy'" in capsys.readouterr().out
    # not blank: the drawings are on it
    assert sheet[..., :3].min() < 60


def test_preview_refuses_a_bad_grid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["artset", "preview", "ink", "-o", str(tmp_path / "x.png"), "--grid", "0x3"]) == 2
    assert "inkface: error: --grid '0x3' is out of range" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
