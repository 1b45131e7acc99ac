"""Left and right eyes as separate parts (issue 21): winks, the two formats, old sets.

The rule under test: the cartoon eye driven by ``eyelid_left`` (the subject's left eye)
is on the screen's right, where the subject's left eye is in the unmirrored camera
frames; for a split set that is the right half of its ``[[eyes]]`` drawings.
"""

from __future__ import annotations

import hashlib
import shutil
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from inkface.protocol import NEUTRAL, dequantise, param_index, quantise
from inkface.receiver.artset import (
    ArtSet,
    load_artset,
    resolve_artset,
    validate_artset,
)
from inkface.receiver.images import encode_png
from inkface.receiver.reference import canvas_to_output, compose_canvas, render_reference
from inkface.receiver.synthetic import make_tiny_artset
from inkface.receiver.training import TrainingPick, TrainingProfile, apply_training
from inkface.receiver.web_export import export_artset

SET = "ink"
SIZE = (320, 240)
LEFT_LID, RIGHT_LID = param_index("eyelid_left"), param_index("eyelid_right")
THIRDPARTY = Path(__file__).resolve().parents[1] / "data" / "thirdparty_artset"


def _params(left: float, right: float) -> np.ndarray:
    """The neutral face with these eyelids, as the stream carries it (codes)."""
    params = NEUTRAL.copy()
    params[LEFT_LID], params[RIGHT_LID] = left, right
    return dequantise(quantise(params))


SHUT, OPEN = 0.015, 0.12
WINK = _params(SHUT, OPEN)  # the subject's left eye shut, the right one open


@pytest.fixture(scope="module")
def ink() -> ArtSet:
    return load_artset(SET)


def _split_x(artset: ArtSet) -> float:
    """The output x of the left edge of eye_left (the cut between a split set's halves)."""
    left = artset.part("eye_left").region
    cut = np.array([left.x, left.y + left.height / 2, 1.0])
    return float((canvas_to_output(artset, WINK, SIZE) @ cut)[0])


def _check_wink(artset: ArtSet, render: Any) -> None:
    """The screen-right eye is as in the both-shut frame, the screen-left one as in the
    both-open frame (and the two differ there: it is an eye that shut)."""
    wink, shut, opened = (render(p) for p in (WINK, _params(SHUT, SHUT), _params(OPEN, OPEN)))
    cut = round(_split_x(artset))
    margin = 3  # bilinear reads across the cut
    left, right = slice(0, cut - margin), slice(cut + margin, SIZE[0])
    for side, same, other in ((right, shut, opened), (left, opened, shut)):
        assert np.abs(wink[:, side].astype(int) - same[:, side]).max() <= 2
        assert np.abs(wink[:, side].astype(int) - other[:, side]).sum() > 2000


def test_bundled_sets_have_separate_eyes() -> None:
    for name in ("ink", "blue", "wavy", "monster", "sketch"):
        artset = load_artset(name)
        assert [p.name for p in artset.parts] == ["eye_left", "eye_right", "mouths"]
        left, right = artset.parts[:2]
        eyes = artset.eyes  # the drawings as drawn, before the split
        assert [p.name for p in artset.drawn_parts] == ["eyes", "mouths"]
        assert right.region.x == eyes.region.x  # eye_right on the screen's left
        assert left.region.x == eyes.region.x + right.region.width
        assert left.parameter_indices == (3, 5) and right.parameter_indices == (4, 6)
        assert left.lines.shape[1] > 0 and right.lines.shape[1] > 0
        assert not artset.warnings
        for drawing, half in zip(eyes.drawings, left.drawings, strict=True):
            np.testing.assert_array_equal(half.training, drawing.training[[0, 2]])


def test_wink_reference(ink: ArtSet) -> None:
    _check_wink(ink, lambda p: render_reference(ink, p, SIZE))


def test_wink_gl(ink: ArtSet, gl_context: Any) -> None:
    gl = pytest.importorskip("inkface.receiver.gl")
    renderer = gl.Renderer(gl_context, ink, SIZE)
    try:
        _check_wink(ink, lambda p: renderer.render(p, 0))
        frame = renderer.render(WINK, 0)
    finally:
        renderer.release()
    reference = render_reference(ink, WINK, SIZE)
    assert np.abs(frame.astype(int) - reference).mean() < 1.0


def test_flows_are_the_whole_drawings_columns(ink: ArtSet) -> None:
    """The dense correspondence is validated on the whole eyes and sliced per half; the
    bundled grid (4 px cells) lines up with the cut, so the slice is exact."""
    whole = ink.eyes.flows
    assert whole is not None
    columns = whole.shape[2] // 2
    left, right = ink.part("eye_left").flows, ink.part("eye_right").flows
    assert left is not None and right is not None
    np.testing.assert_allclose(right, whole[:, :, :columns], atol=1e-5)
    np.testing.assert_allclose(left, whole[:, :, columns:], atol=1e-5)


# -- old sets ---------------------------------------------------------------------------


def _frames(artset: ArtSet) -> list[bytes]:
    cases = [NEUTRAL, WINK, _params(0.2, 0.0)]
    return [render_reference(artset, p, (160, 120)).tobytes() for p in cases]


@pytest.mark.parametrize("explicit", ["", "split_eyes = false\n"])
def test_old_format_set_renders_as_before(tmp_path: Path, explicit: str) -> None:
    """A set without split_eyes keeps one eyes part driven by all four eye parameters,
    and renders byte-identically with split_eyes absent or false; an old set's eyes
    respond to both eyelids together (there is no wink)."""
    folder = make_tiny_artset(tmp_path / "old")
    manifest = folder / "artset.toml"
    text = manifest.read_text(encoding="utf-8")
    manifest.write_text(text.replace("\nmouth = [", f"\n{explicit}mouth = [", 1), "utf-8")
    artset = load_artset(folder)
    assert [p.name for p in artset.parts] == ["eyes", "mouths"]
    assert artset.eyes.parameter_indices == (3, 4, 5, 6)
    assert artset.drawn_parts == artset.parts and artset.drawn_eyes is None
    plain = load_artset(make_tiny_artset(tmp_path / "plain"))
    assert _frames(artset) == _frames(plain)


def test_thirdparty_set_loads_as_before() -> None:
    artset = load_artset(THIRDPARTY)
    assert [p.name for p in artset.parts] == ["eyes", "mouths"]
    assert artset.layout.split_eyes is None and artset.layout.eye_left is None


def test_old_set_gl_matches_reference(gl_context: Any, tmp_path: Path) -> None:
    gl = pytest.importorskip("inkface.receiver.gl")
    artset = load_artset(make_tiny_artset(tmp_path / "old"))
    renderer = gl.Renderer(gl_context, artset, SIZE)
    try:
        frame = renderer.render(WINK, 0)
    finally:
        renderer.release()
    assert np.abs(frame.astype(int) - render_reference(artset, WINK, SIZE)).mean() < 1.0


# -- separate drawings ------------------------------------------------------------------


def _toml_lines(lines: np.ndarray) -> str:
    rows = [f"[[{p[0]:.4f}, {p[1]:.4f}], [{q[0]:.4f}, {q[1]:.4f}]]" for p, q in lines]
    return "[" + ", ".join(rows) + "]"


def _separate_copy(source: ArtSet, folder: Path) -> Path:
    """A set with [[eye_left]] / [[eye_right]] drawings cut from ``source``'s split eyes
    (same heads and mouths; no dense correspondence)."""
    shutil.copytree(source.root, folder, ignore=shutil.ignore_patterns("correspondence.npz"))
    manifest = resolve_artset(folder)
    doc = tomllib.loads(manifest.read_text(encoding="utf-8"))
    layout = doc["layout"]
    text = [
        "format = 1\n[meta]\n",
        *(f"{key} = {_value(value)}\n" for key, value in doc["meta"].items()),
        "[layout]\n",
        f"pupil_midpoint = {_value(layout['pupil_midpoint'])}\n",
        f"neutral_pupil = {_value(layout['neutral_pupil'])}\n",
        f"mouth = {_value(layout['mouth'])}\n",
    ]
    for side in ("eye_left", "eye_right"):
        region = source.part(side).region
        text.append(f"{side} = [{region.x}, {region.y}, {region.width}, {region.height}]\n")
    for head in doc["heads"]:
        text.append(f'[[heads]]\nname = "{head["name"]}"\nimage = "{head["image"]}"\n')
    for side in ("eye_left", "eye_right"):
        for drawing in source.part(side).drawings:
            image = f"{side}_{drawing.name}.png"
            (folder / image).write_bytes(encode_png(drawing.image))
            training = ", ".join(repr(float(v)) for v in drawing.training)
            text.append(
                f'[[{side}]]\nname = "{drawing.name}"\nimage = "{image}"\n'
                f"training = [{training}]\nlines = {_toml_lines(drawing.lines)}\n"
            )
    for mouth in doc["mouths"]:
        text.append(
            f'[[mouths]]\nname = "{mouth["name"]}"\nimage = "{mouth["image"]}"\n'
            f"training = {_value(mouth['training'])}\nlines = {_value(mouth['lines'])}\n"
        )
    manifest.write_text("".join(text), encoding="utf-8")
    return folder


def _value(value: object) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return repr(value)


@pytest.fixture(scope="module")
def split_plain(tmp_path_factory: pytest.TempPathFactory) -> ArtSet:
    """The bundled split set without its dense correspondence."""
    folder = tmp_path_factory.mktemp("split") / SET
    shutil.copytree(load_artset(SET).root, folder)
    (folder / "correspondence.npz").unlink()
    return load_artset(folder)


def test_separate_drawings_render_like_the_split_set(
    split_plain: ArtSet, tmp_path: Path, gl_context: Any
) -> None:
    separate = load_artset(_separate_copy(split_plain, tmp_path / "separate"))
    assert [p.name for p in separate.parts] == ["eye_left", "eye_right", "mouths"]
    assert separate.drawn_eyes is None and separate.layout.split_eyes is None
    assert separate.layout.eyes == split_plain.layout.eyes  # the box around both eyes
    for params in (NEUTRAL, WINK, _params(OPEN, SHUT)):
        got = compose_canvas(separate, params)
        want = compose_canvas(split_plain, params)
        assert np.abs(got - want).max() < 2e-3
    _check_wink(separate, lambda p: render_reference(separate, p, SIZE))
    with pytest.raises(Exception, match="eye_left"):
        _ = separate.eyes  # no drawing of both eyes: name the parts it has
    gl = pytest.importorskip("inkface.receiver.gl")
    renderer = gl.Renderer(gl_context, separate, SIZE)
    try:
        frame = renderer.render(WINK, 0)
    finally:
        renderer.release()
    assert np.abs(frame.astype(int) - render_reference(split_plain, WINK, SIZE)).mean() < 1.0


# -- validation -------------------------------------------------------------------------


def _with_layout(tmp_path: Path, extra: str, *, drop_eyes: bool = False) -> list[str]:
    """The problems (str) of a copy of the tiny set with ``extra`` in [layout]."""
    folder = make_tiny_artset(tmp_path / hashlib.sha256(extra.encode()).hexdigest()[:8])
    manifest = folder / "artset.toml"
    text = manifest.read_text(encoding="utf-8")
    if drop_eyes:
        text = "\n".join(t for t in text.split("\n") if not t.startswith("eyes = ["))
    manifest.write_text(text.replace("\nmouth = [", f"\n{extra}\nmouth = [", 1), "utf-8")
    return [str(p) for p in validate_artset(folder)]


def _errors(problems: list[str]) -> list[str]:
    return [p for p in problems if ": error: " in p]


@pytest.mark.parametrize(
    ("extra", "drop_eyes", "expected"),
    [
        ("split_eyes = 0", False, "split_eyes = 0 is not inside"),
        ("split_eyes = 100000", False, "give 0 < x <"),
        ('split_eyes = "middle"', False, "split_eyes must be true, false or an integer"),
        ("eye_left = [0, 0, 8, 8]", False, "has eyes and eye_left/eye_right"),
        ("eye_left = [0, 0, 8, 8]", True, "has eye_left but no eye_right"),
        ("eye_left = [0, 0, 8, 8]\neye_right = [8, 0, 8, 8]", True, "[[eyes]] drawings in a set"),
    ],
)
def test_bad_layouts(tmp_path: Path, extra: str, drop_eyes: bool, expected: str) -> None:
    errors = _errors(_with_layout(tmp_path, extra, drop_eyes=drop_eyes))
    assert any(expected in e for e in errors), errors
    assert all("\n" not in e for e in errors)


def test_split_with_a_half_without_lines_warns(tmp_path: Path) -> None:
    """A cut 2 pixels from the tiny set's eyes' left edge leaves that half no lines."""
    problems = _with_layout(tmp_path, "split_eyes = 2")
    assert not _errors(problems), problems
    assert any(
        ": warning: " in p
        and "the eye_right half of the eyes drawings (x 0..2) has no control" in p
        for p in problems
    ), problems


def _problems(folder: Path, text: str) -> list[str]:
    (folder / "artset.toml").write_text(text, encoding="utf-8")
    return _errors([str(p) for p in validate_artset(folder)])


def test_separate_set_problems(split_plain: ArtSet, tmp_path: Path) -> None:
    folder = _separate_copy(split_plain, tmp_path / "separate")
    good = (folder / "artset.toml").read_text(encoding="utf-8")
    assert not _problems(folder, good)
    head, rest = good.split("[[eye_left]]", 1)
    before, after = rest.split("training = [", 1)
    four = head + "[[eye_left]]" + before + "training = [0.5, 0.5, " + after
    errors = _problems(folder, four)
    assert any("training must be 2 finite numbers (eyelid_left, brow_left)" in e for e in errors)
    split = good.replace("[layout]\n", "[layout]\nsplit_eyes = true\n", 1)
    assert any("split_eyes cuts an [[eyes]] drawing" in e for e in _problems(folder, split))
    mixed = good.replace("mouth = [", "eyes = [0, 0, 8, 8]\nmouth = [", 1)
    assert any("has eyes and eye_left/eye_right" in e for e in _problems(folder, mixed))
    no_regions = good.replace("eye_left = [", "# eye_left = [").replace(
        "eye_right = [", "# eye_right = ["
    )
    no_regions = no_regions.replace("mouth = [", "eyes = [0, 0, 8, 8]\nmouth = [", 1)
    errors = _problems(folder, no_regions)
    assert any("drawings need [layout] eye_left and eye_right" in e for e in errors), errors


# -- training profiles and the web page -------------------------------------------------


def test_training_profile_eyes_map_to_both_halves(ink: ArtSet) -> None:
    point = (0.05, 0.15, 0.25, 0.35)
    profile = TrainingProfile(SET, "me.mp4", 30.0, (TrainingPick("eyes", "wide", 3, point),))
    trained = apply_training(ink, profile)
    wide = [d.name for d in ink.eyes.drawings].index("wide")
    np.testing.assert_allclose(trained.eyes.drawings[wide].training, point)
    np.testing.assert_allclose(trained.part("eye_left").drawings[wide].training, (0.05, 0.25))
    np.testing.assert_allclose(trained.part("eye_right").drawings[wide].training, (0.15, 0.35))
    assert trained.part("eye_left").flows is not None  # the correspondence is kept
    assert trained.mouths is ink.mouths
    points = np.stack([d.training for d in trained.eyes.drawings])
    by_part = ink.training_by_part({"eyes": points})
    np.testing.assert_allclose(by_part["eye_left"], trained.part("eye_left").training_points)


def test_web_export_carries_the_indices(ink: ArtSet, tmp_path: Path) -> None:
    parts = export_artset(ink, cache=False).manifest["parts"]
    assert [(p["name"], p["indices"]) for p in parts] == [
        ("eye_left", [3, 5]),
        ("eye_right", [4, 6]),
        ("mouths", [7, 8, 9]),
    ]
    assert "slice" not in parts[0] and parts[2]["slice"] == [7, 10]
    old = export_artset(load_artset(make_tiny_artset(tmp_path / "old")), cache=False)
    assert [p["indices"] for p in old.manifest["parts"]] == [[3, 4, 5, 6], [7, 8, 9]]
