"""Art-set loading and validation: a good set loads, every broken one names its problem."""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from inkface.receiver import artset as artset_module
from inkface.receiver.artset import ArtSet, ArtSetError, Problem, load_artset, validate_artset
from inkface.receiver.images import read_png, write_png
from inkface.receiver.synthetic import make_tiny_artset


@pytest.fixture()
def editable(tiny_artset_path: Path, tmp_path: Path) -> Path:
    """A private copy of the generated set, to break."""
    return Path(shutil.copytree(tiny_artset_path, tmp_path / "tiny"))


def _edit(folder: Path, old: str, new: str, count: int = 1) -> int:
    """Replace the first ``count`` occurrences of ``old`` in the manifest; returns the
    1-based manifest line of the first replacement."""
    manifest = folder / "artset.toml"
    text = manifest.read_text()
    assert old in text, old
    line = text[: text.index(old)].count("\n") + 1
    manifest.write_text(text.replace(old, new, count))
    return line


def _errors(folder: Path) -> list[Problem]:
    return [p for p in validate_artset(folder) if p.severity == "error"]


def test_generated_set_is_valid(tiny_artset_path: Path) -> None:
    assert validate_artset(tiny_artset_path) == []


def test_loaded_set_has_the_contracted_shapes(tiny_artset: ArtSet) -> None:
    a = tiny_artset
    assert a.meta.name == "tiny" and a.meta.canvas == (256, 256)
    assert len(a.heads) == 2 and len(a.eyes.drawings) == 3 and len(a.mouths.drawings) == 4
    for head in a.heads:
        assert head.image.shape == (256, 256, 4) and head.image.dtype == np.uint8
    for part, k in ((a.eyes, 4), (a.mouths, 3)):
        width, height = part.size
        for drawing in part.drawings:
            assert drawing.image.shape == (height, width, 4) and drawing.image.dtype == np.uint8
            assert drawing.lines.dtype == np.float32 and drawing.lines.shape[1:] == (2, 2)
            assert drawing.training.shape == (k,) and drawing.training.dtype == np.float64
            assert not drawing.image.flags.writeable
        assert part.training_points.shape == (len(part.drawings), k)
        assert part.mapping.mode == "delaunay"
    assert a.parts == (a.eyes, a.mouths)
    assert len(a.content_hash) == 64 and a.warnings == ()


def test_content_hash_follows_the_content(tiny_artset: ArtSet, editable: Path) -> None:
    assert load_artset(editable).content_hash == tiny_artset.content_hash
    _edit(editable, 'style = "generated test shapes"', 'style = "other"')
    assert load_artset(editable).content_hash != tiny_artset.content_hash


def test_generation_is_deterministic(tiny_artset_path: Path, tmp_path: Path) -> None:
    again = make_tiny_artset(tmp_path / "again")
    for file in sorted(tiny_artset_path.iterdir()):
        assert (again / file.name).read_bytes() == file.read_bytes(), file.name


def test_manifest_file_and_folder_both_resolve(tiny_artset_path: Path) -> None:
    assert load_artset(tiny_artset_path / "artset.toml").meta.name == "tiny"
    assert load_artset(str(tiny_artset_path)).meta.name == "tiny"


def _missing_image(folder: Path) -> tuple[int, str, str]:
    (folder / "mouth_smile.png").unlink()
    line = (folder / "artset.toml").read_text().split("\n").index('image = "mouth_smile.png"') + 1
    return line, "mouths 'smile'", "not found"


def _wrong_size(folder: Path) -> tuple[int, str, str]:
    write_png(folder / "eyes_wide.png", np.zeros((10, 20, 4), np.uint8))
    line = (folder / "artset.toml").read_text().split("\n").index('image = "eyes_wide.png"') + 1
    return line, "eyes 'wide'", "is 20x10 pixels, the eyes region is 160x72"


def _head_wrong_size(folder: Path) -> tuple[int, str, str]:
    write_png(folder / "head_1.png", np.zeros((100, 100, 4), np.uint8))
    line = (folder / "artset.toml").read_text().split("\n").index('image = "head_1.png"') + 1
    return line, "heads 'head_1'", "the canvas is 256x256"


def _not_png(folder: Path) -> tuple[int, str, str]:
    (folder / "mouth_open.png").write_bytes(b"GIF89a not a png at all")
    line = (folder / "artset.toml").read_text().split("\n").index('image = "mouth_open.png"') + 1
    return line, "mouths 'open'", "not a PNG"


def _line_count(folder: Path) -> tuple[int, str, str]:
    text = (folder / "artset.toml").read_text()
    start = text.index('name = "closed"')
    block = text.index("lines = [", start)
    row_end = text.index("\n", text.index("],\n", block) + 1)
    (folder / "artset.toml").write_text(text[: block + 10] + text[row_end + 1 :])
    line = text[:block].count("\n") + 1
    return line, "eyes 'closed'", "has 5 control lines, eyes 'open' has 6"


def _zero_length(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, "[[27.2, 23.64], [59.2, 23.64]]", "[[27.2, 23.64], [27.2, 23.64]]")
    return line, "eyes 'open'", "control line 0 has zero length"


def _training_length(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, "training = [0.5, 0.3, 0.4]", "training = [0.5, 0.3]")
    return (
        line,
        "mouths 'o'",
        "training must be 3 finite numbers (mouth_width, lip_upper, lip_lower), got 2",
    )


def _training_nan(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, "training = [0.5, 0.3, 0.4]", "training = [0.5, nan, 0.4]")
    return line, "mouths 'o'", "training must be 3 finite numbers"


def _region_off_canvas(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, "mouth = [78, 158, 100, 64]", "mouth = [178, 200, 100, 64]")
    return line, "", "mouth region [178, 200, 100, 64] is off the 256x256 canvas"


def _duplicate_name(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, 'name = "smile"', 'name = "neutral"')
    return line, "mouths[1]", "duplicate name 'neutral' (also mouths[0])"


def _format(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, "format = 1", "format = 2")
    return line, "", "format is 2, this reader knows format 1"


def _toml_syntax(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, 'author = "inkface tests"', 'author = "inkface tests')
    return line, "", "TOML syntax"


def _no_mouths(folder: Path) -> tuple[int, str, str]:
    text = (folder / "artset.toml").read_text()
    (folder / "artset.toml").write_text(text[: text.index("[[mouths]]")])
    return 0, "", "no [[mouths]] drawings"


def _bad_line_point(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, "[[100.8, 23.64], [132.8, 23.64]]", "[[100.8, 23.64], [132.8]]")
    return line, "eyes 'open'", "control line 3 must be [[x0, y0], [x1, y1]] finite numbers"


def _unset_variable(folder: Path) -> tuple[int, str, str]:
    line = _edit(folder, 'image = "head_0.png"', 'image = "${INKFACE_SURELY_UNSET_VAR}/head_0.png"')
    return line, "heads 'head_0'", "environment variable INKFACE_SURELY_UNSET_VAR, which is not set"


BREAKAGES: dict[str, Callable[[Path], tuple[int, str, str]]] = {
    "missing image": _missing_image,
    "image size": _wrong_size,
    "head size": _head_wrong_size,
    "not a png": _not_png,
    "line count": _line_count,
    "zero-length line": _zero_length,
    "training length": _training_length,
    "training nan": _training_nan,
    "region off canvas": _region_off_canvas,
    "duplicate name": _duplicate_name,
    "format": _format,
    "toml syntax": _toml_syntax,
    "no mouths": _no_mouths,
    "bad line point": _bad_line_point,
    "unset variable": _unset_variable,
}


@pytest.mark.parametrize("breakage", sorted(BREAKAGES))
def test_broken_set_names_file_drawing_and_line(editable: Path, breakage: str) -> None:
    line, drawing, message = BREAKAGES[breakage](editable)
    errors = _errors(editable)
    assert errors, "no error reported"
    matching = [p for p in errors if message in p.message]
    assert matching, [str(p) for p in errors]
    problem = matching[0]
    assert problem.file.endswith("artset.toml")
    assert (problem.drawing or "") == drawing
    if line:
        assert problem.line == line, str(problem)
        assert f"artset.toml:{line}: error: " in str(problem)
    with pytest.raises(ArtSetError, match="artset.toml"):
        load_artset(editable)


def test_every_problem_is_reported_not_just_the_first(editable: Path) -> None:
    _zero_length(editable)
    _training_length(editable)
    _missing_image(editable)
    assert len(_errors(editable)) == 3
    with pytest.raises(ArtSetError, match=r"and 2 more"):
        load_artset(editable)


def test_fewer_than_three_drawings_is_a_warning_with_a_fallback(tmp_path: Path) -> None:
    folder = make_tiny_artset(tmp_path / "few", mouths=2, eyes=1, heads=1)
    problems = validate_artset(folder)
    assert problems and all(p.severity == "warning" for p in problems)
    assert any("only 2 [[mouths]]" in p.message for p in problems)
    assert any("only 1 [[eyes]]" in p.message for p in problems)
    loaded = load_artset(folder)
    assert loaded.mouths.mapping.mode == "linear"
    assert loaded.eyes.mapping.mode == "nearest"
    assert len(loaded.warnings) == len(problems)


def test_duplicate_training_points_warn(editable: Path) -> None:
    _edit(editable, "training = [0.5, 0.3, 0.4]", "training = [0.82, 0.1, 0.15]")
    problems = validate_artset(editable)
    assert [p.severity for p in problems] == ["warning"]
    assert "same (projected) training point" in problems[0].message
    assert load_artset(editable).mouths.mapping.mode == "delaunay"


def test_out_of_range_training_and_stray_lines_warn(editable: Path) -> None:
    _edit(editable, "training = [0.5, 0.3, 0.4]", "training = [0.5, 0.3, 1.4]")
    _edit(editable, "[[27.2, 23.64], [59.2, 23.64]]", "[[27.2, 23.64], [163.0, 23.64]]")
    _edit(editable, 'licence = "CC0-1.0"', 'licence = "CC0-1.0"\ncolour = "red"')
    messages = [p.message for p in validate_artset(editable) if p.severity == "warning"]
    assert any("lip_lower = 1.4 is outside its range" in m for m in messages)
    assert "1 of 6 control lines leave the 160x72 drawing (lines 0)" in messages
    assert any("unknown key [meta].colour" in m for m in messages)
    load_artset(editable)


def test_control_lines_far_off_the_drawing_are_an_error(editable: Path) -> None:
    """Lines given in canvas coordinates (region offset not subtracted) are refused."""
    text = (editable / "artset.toml").read_text()
    start = text.index('name = "wide"')
    end = text.index("\n]\n", start)
    line = text[:start].count("\n") + 5  # the first segment of that drawing's lines

    def to_canvas(match: re.Match[str]) -> str:
        return f"[{float(match[1]) + 48:g}, {float(match[2]) + 60:g}]"

    block = re.sub(r"\[([\d.]+), ([\d.]+)\]", to_canvas, text[start:end])
    (editable / "artset.toml").write_text(text[:start] + block + text[end:])
    errors = _errors(editable)
    assert len(errors) == 1, [str(e) for e in errors]
    assert errors[0].drawing == "eyes 'wide'" and errors[0].line == line
    assert "canvas coordinates minus the region's x, y" in errors[0].message


def test_crop_fill_and_mask(editable: Path) -> None:
    big = np.zeros((100, 200, 4), np.uint8)
    big[10:74, 5:105] = (10, 20, 30, 128)
    write_png(editable / "sheet.png", big)
    _edit(
        editable,
        'image = "mouth_o.png"',
        'image = "sheet.png"\ncrop = [5, 10, 100, 64]\nfill = [200, 100, 0]',
    )
    mask = np.full((256, 256), 128, np.uint8)
    write_png(editable / "mask.png", np.dstack([mask, mask, mask]))
    _edit(editable, 'image = "head_1.png"', 'image = "head_1.png"\nmask = "mask.png"')
    loaded = load_artset(editable)
    drawing = loaded.mouths.drawings[3]
    expected = (np.array([10, 20, 30]) * 128 + np.array([200, 100, 0]) * 127 + 127) // 255
    assert (drawing.image[..., :3] == expected).all() and (drawing.image[..., 3] == 255).all()
    original = read_png(editable / "head_1.png")[..., 3].astype(int)
    assert (loaded.heads[1].image[..., 3] == (original * 128 + 127) // 255).all()


def test_crop_past_the_edge_is_transparent_and_size_checked(editable: Path) -> None:
    write_png(editable / "small.png", np.full((20, 20, 4), 255, np.uint8))
    line = _edit(editable, 'image = "mouth_o.png"', 'image = "small.png"\ncrop = [-5, -5, 100, 60]')
    errors = _errors(editable)
    assert len(errors) == 1 and "cropped to [-5, -5, 100, 60]" in errors[0].message
    assert errors[0].line == line + 1
    cropped = artset_module_crop(np.full((20, 20, 4), 255, np.uint8), -5, -5, 30, 30)
    assert cropped[:5].max() == 0 and cropped[5:25, 5:25].min() == 255 and cropped[25:].max() == 0


def artset_module_crop(image: np.ndarray, x: int, y: int, w: int, h: int) -> np.ndarray:
    from inkface.receiver._artset_images import _crop

    return _crop(image, x, y, w, h)


def test_environment_variables_and_relative_paths(
    editable: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    elsewhere = editable.parent / "elsewhere"
    elsewhere.mkdir()
    shutil.move(str(editable / "head_0.png"), elsewhere / "head_0.png")
    _edit(editable, 'image = "head_0.png"', 'image = "../elsewhere/head_0.png"')
    load_artset(editable)
    _edit(editable, 'image = "../elsewhere/head_0.png"', 'image = "${INKFACE_TEST_ART}/head_0.png"')
    monkeypatch.setenv("INKFACE_TEST_ART", str(elsewhere))
    load_artset(editable)


def test_missing_manifest_and_unknown_name(tmp_path: Path) -> None:
    with pytest.raises(ArtSetError, match="no art set 'no-such-set'"):
        load_artset("no-such-set")
    with pytest.raises(ArtSetError, match="folder has no artset.toml"):
        load_artset(tmp_path)
    problems = validate_artset(tmp_path / "nothing-here")
    assert len(problems) == 1 and problems[0].severity == "error"


def test_installed_sets_are_found_by_name(
    tiny_artset_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = tmp_path / "bundled"
    root.mkdir()
    shutil.copytree(tiny_artset_path, root / "tiny")
    (root / "not-a-set").mkdir()
    monkeypatch.setattr(artset_module, "installed_root", lambda: root)
    assert artset_module.installed_artsets() == ["tiny"]
    assert load_artset("tiny").root == root / "tiny"


def test_the_real_installed_root_is_the_artsets_package() -> None:
    root = artset_module.installed_root()
    assert (root / "__init__.py").is_file()
    names = artset_module.installed_artsets()
    assert names == sorted(names) and all((root / n / "artset.toml").is_file() for n in names)


def test_toml_line_numbers_survive_tricky_syntax() -> None:
    from inkface.receiver._tomllines import TomlLines

    text = "\n".join(
        [
            "format = 1  # a comment with [[brackets]]",
            "[meta]",
            'name = "a [not a header]"',
            "[[eyes]]",
            "lines = [  # comment",
            "  [[1, 2], [3, 4]],",
            "  # [[9, 9], [9, 9]],",
            '  [[5, 6], [7, 8]], [[0, 0], [1, "]]"]],',
            "]",
            "[[eyes]]",
            "training = [0.1,",
            "  0.2]",
            "lines = []",
        ]
    )
    where = TomlLines(text)
    assert where.key("", 0, "format") == 1
    assert where.table("meta") == 2 and where.key("meta", 0, "name") == 3
    assert where.table("eyes", 0) == 4 and where.table("eyes", 1) == 10
    assert [where.item("eyes", 0, "lines", n) for n in range(3)] == [6, 8, 8]
    assert where.item("eyes", 0, "lines", 7) == 5  # past the end: the key's line
    assert where.item("eyes", 1, "training", 1) == 12
    assert where.key("eyes", 1, "lines") == 13
    assert where.table("mouths") is None and where.key("eyes", 5, "x") is None


def test_png_round_trip_and_formats(tmp_path: Path) -> None:
    import cv2

    rng = np.random.default_rng(0)
    rgba = rng.integers(0, 256, (17, 23, 4), dtype=np.uint8)
    write_png(tmp_path / "a.png", rgba)
    np.testing.assert_array_equal(read_png(tmp_path / "a.png"), rgba)
    np.testing.assert_array_equal(
        cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED), rgba[..., [2, 1, 0, 3]]
    )
    grey = rng.integers(0, 256, (9, 11), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), grey)
    loaded = read_png(tmp_path / "g.png")
    assert (loaded[..., 0] == grey).all() and (loaded[..., 3] == 255).all()
    deep = (rng.integers(0, 65536, (5, 6, 3))).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "d.png"), deep)
    assert np.abs(read_png(tmp_path / "d.png")[..., 0].astype(int) - (deep[..., 2] >> 8)).max() <= 1
    from inkface.receiver.images import ImageError

    (tmp_path / "bad.png").write_bytes((tmp_path / "a.png").read_bytes()[:60])
    with pytest.raises(ImageError, match="bad.png"):
        read_png(tmp_path / "bad.png")
