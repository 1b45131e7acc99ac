"""Layered input for ``inkface artset annotate``: .ora (our reader and writer) and .psd."""

from __future__ import annotations

import io
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from cli_run import main_within

from inkface.authoring import layered
from inkface.authoring.layered import Layer, classify, read_ora, read_psd, role, write_ora
from inkface.receiver.artset import ArtSet, load_artset, validate_artset
from inkface.receiver.images import encode_png


def _on_canvas(image: np.ndarray, canvas: tuple[int, int], x: int, y: int) -> np.ndarray:
    width, height = canvas
    out = np.zeros((height, width, 4), np.uint8)
    out[y : y + image.shape[0], x : x + image.shape[1]] = image
    return out


def _layers(artset: ArtSet, grouped: bool) -> list[Layer]:
    """The set's drawings as canvas-sized layers, bottom-up: a hidden sketch, the heads,
    then the parts, in groups (``eyes``, ``mouths``) or named ``eyes/NAME``."""
    canvas = artset.meta.canvas
    sketch = np.zeros((canvas[1], canvas[0], 4), np.uint8)
    sketch[5:9, 5:60] = (255, 0, 0, 255)
    layers = [Layer((), "sketch", sketch, visible=False)]
    layers += [Layer(("heads",), h.name, h.image) for h in artset.heads]
    for part, group, region in (
        (artset.eyes, "eyes", artset.layout.eyes),
        (artset.mouths, "mouths", artset.layout.mouth),
    ):
        for k, drawing in enumerate(part.drawings):
            image = _on_canvas(drawing.image, canvas, region.x, region.y)
            visible = k == 0  # hidden layers count
            if grouped:
                layers.append(Layer(("drawings", group), drawing.name, image, visible))
            else:
                layers.append(Layer((), f"{group}/{drawing.name}", image, visible))
    return layers


@pytest.mark.parametrize("grouped", [True, False])
def test_ora_round_trip(tiny_artset: ArtSet, tmp_path: Path, grouped: bool) -> None:
    layers = _layers(tiny_artset, grouped)
    path = tmp_path / "face.ora"
    write_ora(path, tiny_artset.meta.canvas, layers)
    with zipfile.ZipFile(path) as archive:
        assert archive.namelist()[0] == "mimetype"
        assert archive.read("mimetype") == b"image/openraster"
    canvas, read = read_ora(path)
    assert canvas == tiny_artset.meta.canvas
    assert [(r.groups, r.name, r.visible) for r in read] == [
        (w.groups, w.name, w.visible) for w in layers
    ]
    for r, w in zip(read, layers, strict=True):
        np.testing.assert_array_equal(r.image, w.image)
    found = classify(canvas, read)
    assert [name for name, _ in found.heads] == [h.name for h in tiny_artset.heads]
    assert [name for name, _ in found.eyes] == [d.name for d in tiny_artset.eyes.drawings]
    assert [name for name, _ in found.mouths] == [d.name for d in tiny_artset.mouths.drawings]
    assert found.ignored == ["sketch"]


def _psd(artset: ArtSet, path: Path) -> None:
    from psd_tools import PSDImage

    width, height = artset.meta.canvas
    document = PSDImage.new("RGBA", (width, height))
    heads = document.create_group(name="heads")
    for head in artset.heads:
        heads.create_pixel_layer_from_array(head.image, name=head.name)
    for part, group_name, region in (
        (artset.eyes, "eyes", artset.layout.eyes),
        (artset.mouths, "mouths", artset.layout.mouth),
    ):
        group = document.create_group(name=group_name)
        for k, drawing in enumerate(part.drawings):
            layer = group.create_pixel_layer_from_array(
                drawing.image, name=drawing.name, top=region.y, left=region.x
            )
            layer.visible = k == 0
    document.save(path)


def test_psd_round_trip(tiny_artset: ArtSet, tmp_path: Path) -> None:
    pytest.importorskip("psd_tools")
    path = tmp_path / "face.psd"
    _psd(tiny_artset, path)
    canvas, layers = read_psd(path)
    assert canvas == tiny_artset.meta.canvas
    found = classify(canvas, layers)
    assert [name for name, _ in found.eyes] == [d.name for d in tiny_artset.eyes.drawings]
    region = tiny_artset.layout.mouth
    for (name, image), drawing in zip(found.mouths, tiny_artset.mouths.drawings, strict=True):
        assert name == drawing.name
        crop = image[region.y : region.y + region.height, region.x : region.x + region.width]
        np.testing.assert_array_equal(crop, drawing.image)
    np.testing.assert_array_equal(found.heads[0][1], tiny_artset.heads[0].image)


@pytest.mark.parametrize("suffix", [".ora", ".psd"])
def test_annotate_a_layered_file(
    suffix: str, tiny_artset: ArtSet, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / f"face{suffix}"
    if suffix == ".psd":
        pytest.importorskip("psd_tools")
        _psd(tiny_artset, path)
    else:
        write_ora(path, tiny_artset.meta.canvas, _layers(tiny_artset, grouped=True))
    assert main_within(600, ["artset", "annotate", str(path), "--no-dense"]) == 0
    out = tmp_path / "face"
    assert [p for p in validate_artset(out) if p.severity == "error"] == []
    made = load_artset(out)
    assert [d.name for d in made.mouths.drawings] == [d.name for d in tiny_artset.mouths.drawings]
    assert made.layout.mouth == tiny_artset.layout.mouth
    assert (out / "mouth_a.png").is_file() or any(out.glob("mouth_*.png"))
    assert "art set written" in capsys.readouterr().out


def test_naming() -> None:
    blank = np.zeros((1, 1, 4), np.uint8)

    def named(groups: tuple[str, ...], name: str) -> tuple[str, str] | None:
        return role(Layer(groups, name, blank))

    assert named(("Eyes",), "closed") == ("eyes", "closed")
    assert named(("face", "mouth"), "o") == ("mouths", "o")
    assert named(("mouths",), "mouth_smile") == ("mouths", "smile")
    assert named((), "eyes/wide") == ("eyes", "wide")
    assert named((), "mouth_smile") == ("mouths", "smile")
    assert named((), "eye-angry") == ("eyes", "angry")
    assert named((), "head") == ("heads", "head")
    assert named(("heads",), "b") == ("heads", "b")
    assert named((), "Background") is None


def _ora(path: Path, stack: bytes, files: dict[str, bytes] | None = None) -> None:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("mimetype", "image/openraster")
        archive.writestr("stack.xml", stack)
        for name, data in (files or {}).items():
            archive.writestr(name, data)
    path.write_bytes(buffer.getvalue())


_PIXEL = encode_png(np.zeros((4, 4, 4), np.uint8))
_HOSTILE = {
    "entity": (
        b'<?xml version="1.0"?><!DOCTYPE image [<!ENTITY a "aaaa">]>'
        b'<image w="8" h="8"><stack><layer name="&a;" src="x.png"/></stack></image>',
        {"x.png": _PIXEL},
    ),
    "huge-canvas": (b'<image w="100000" h="8"><stack/></image>', {}),
    "missing-layer-file": (
        b'<image w="8" h="8"><stack><layer name="head" src="data/nope.png"/></stack></image>',
        {},
    ),
    "not-xml": (b"<image", {}),
    "bad-png": (
        b'<image w="8" h="8"><stack><layer name="head" src="x.png"/></stack></image>',
        {"x.png": b"\x89PNG\r\n\x1a\nbroken"},
    ),
    "too-deep": (
        b'<image w="8" h="8">' + b"<stack>" * 40 + b"</stack>" * 40 + b"</image>",
        {},
    ),
    "no-drawings": (
        b'<image w="8" h="8"><stack><layer name="head" src="x.png"/></stack></image>',
        {"x.png": _PIXEL},
    ),
}


@pytest.mark.parametrize("problem", sorted(_HOSTILE))
def test_bad_ora_is_one_line_exit_2_nothing_written(
    problem: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    stack, files = _HOSTILE[problem]
    path = tmp_path / "bad.ora"
    _ora(path, stack, files)
    assert main_within(60, ["artset", "annotate", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("inkface: error: "), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.ora"]


@pytest.mark.parametrize("data", [b"", b"PK\x03\x04junk", b"8BPS" + b"\x00" * 40])
def test_not_a_layered_file(
    data: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for suffix in (".ora", ".psd"):
        path = tmp_path / f"x{suffix}"
        path.write_bytes(data)
        assert main_within(60, ["artset", "annotate", str(path)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
        path.unlink()
    assert list(tmp_path.iterdir()) == []


def test_psd_without_the_extra_names_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "face.psd"
    path.write_bytes(
        b"8BPS\x00\x01" + b"\x00" * 6 + b"\x00\x04" + b"\x00\x00\x00\x08" * 2 + b"\x00\x08\x00\x03"
    )
    monkeypatch.setitem(sys.modules, "psd_tools", None)
    assert main_within(60, ["artset", "annotate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("pip install 'inkface[authoring]'"), err
    assert "missing module psd_tools" in err
    assert layered.MAX_SIDE == 4096
