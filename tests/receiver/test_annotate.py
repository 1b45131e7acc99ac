"""``inkface artset annotate DIR``: proposed lines, a valid set that renders, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_run import main_within

from inkface.authoring import annotate
from inkface.protocol import NEUTRAL, Recording, param_index, write_recording
from inkface.receiver.artset import load_artset, validate_artset
from inkface.receiver.images import write_png
from inkface.receiver.reference import render_reference


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _errors(folder: Path) -> list[str]:
    return [str(p) for p in validate_artset(folder) if p.severity == "error"]


def test_named_training_values_are_the_bundled_sets() -> None:
    from inkface.artsets.draw import faces

    eyes = {e.name: tuple(faces.training_of_eyes(e)) for e in faces.EYES}
    mouths = {m.name: tuple(faces.training_of_mouth(m)) for m in faces.MOUTHS}
    assert {"eyes": eyes, "mouths": mouths} == annotate.NAMED_TRAINING


@pytest.mark.slow
def test_a_bundled_set_exported_without_lines_annotates_to_a_valid_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    hand = load_artset("ink")
    folder = tmp_path / "ink-drawings"
    annotate.export_drawings(hand, folder)  # canvas-sized layers, no lines
    argv = ["artset", "annotate", str(folder), "--no-dense", "--json", "--split-eyes", "no"]
    assert main_within(600, argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert _errors(folder) == []
    made = load_artset(folder)
    # the regions are found from the layers (opaque sheets: their boxes), the training
    # points from the bundled drawing names, the pupils from the neutral eyes
    assert made.layout.eyes == hand.layout.eyes and made.layout.mouth == hand.layout.mouth
    for part, hand_part in ((made.eyes, hand.eyes), (made.mouths, hand.mouths)):
        by_name = {d.name: d.training for d in hand_part.drawings}
        for drawing in part.drawings:
            np.testing.assert_allclose(drawing.training, by_name[drawing.name])
        assert 4 <= part.lines.shape[1] <= annotate.MAX_PROPOSED
        assert report["parts"][part.name]["training_from"] == ["named"] * len(part.drawings)
    assert abs(made.layout.pupil_midpoint[0] - 256) < 3
    assert abs(made.layout.pupil_midpoint[1] - 222) < 8
    frame = render_reference(made, NEUTRAL, (160, 120))
    assert frame.shape[:2] == (120, 160) and float(frame[..., 3].max()) > 0
    assert (folder / annotate.SHEET).stat().st_size > 1000


def test_canvas_sized_layers_annotate_to_a_valid_set(
    tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The fast version of the bundled-set export: the tiny set's drawings as canvas-sized
    layers, its open eyes renamed ``neutral`` (every drawing then has a bundled name)."""
    tiny = load_artset(tiny_artset_path)
    folder = tmp_path / "layers"
    annotate.export_drawings(tiny, folder)  # canvas-sized layers, no lines
    (folder / "eyes_open.png").rename(folder / "eyes_neutral.png")
    argv = ["artset", "annotate", str(folder), "--no-dense", "--json", "--split-eyes", "no"]
    assert main_within(600, argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert _errors(folder) == []
    made = load_artset(folder)
    # the regions are found from the layers (opaque sheets: their boxes), the training
    # points from the bundled drawing names, the pupils from the neutral eyes
    assert made.layout.eyes == tiny.layout.eyes and made.layout.mouth == tiny.layout.mouth
    assert made.layout.split_eyes is None
    for part in (made.eyes, made.mouths):
        table = annotate.NAMED_TRAINING[part.name]
        for drawing in part.drawings:
            np.testing.assert_allclose(drawing.training, table[drawing.name])
        assert 2 <= part.lines.shape[1] <= annotate.MAX_PROPOSED
        assert report["parts"][part.name]["training_from"] == ["named"] * len(part.drawings)
        assert report["parts"][part.name]["judged"] is None  # --no-dense: the quick choice
    eyes = tiny.layout.eyes
    assert abs(made.layout.pupil_midpoint[0] - (eyes.x + eyes.width / 2)) < 4
    assert eyes.y < made.layout.pupil_midpoint[1] < eyes.y + eyes.height
    frame = render_reference(made, NEUTRAL, (160, 120))
    assert frame.shape[:2] == (120, 160) and float(frame[..., 3].max()) > 0
    assert (folder / annotate.SHEET).stat().st_size > 1000


def _eye(height: int) -> np.ndarray:
    """A small eye: an ellipse of ``height`` px half-height and a brow, on white."""
    image = np.full((48, 64, 4), 255, np.uint8)
    cv2.ellipse(image, (32, 24), (20, height), 0, 0, 360, (0, 0, 0, 255), 2)
    cv2.line(image, (12, 8), (52, 8 - height // 4), (0, 0, 0, 255), 2)
    return image


@pytest.mark.parametrize(
    ("figures", "winner"),
    [
        ([(0.05, 0.0), (0.01, 0.9), (0.03, 0.0)], 1),  # the least ghost, whatever its rank
        ([(0.0100, 0.5), (0.0105, 0.1), (0.03, 0.0)], 1),  # a tie: the least extra ink
    ],
)
def test_the_candidate_kept_is_the_judges_least_ghost_then_least_extra_ink(
    figures: list[tuple[float, float]], winner: int
) -> None:
    images = [_eye(h) for h in (10, 3, 14)]
    quick = annotate.propose_lines(images, 0)
    ghosts = quick.ghosts
    assert quick.judged is None and quick.dense is None and ghosts
    assert quick.method == min(ghosts, key=lambda name: ghosts[name])
    judged: list[np.ndarray] = []
    messages: list[str] = []

    def judge(lines: np.ndarray) -> tuple[list[tuple[float, float]], np.ndarray]:
        judged.append(lines)
        flows = np.full((3, 12, 16, 2), len(judged), np.float32)
        return [(figures + [(0.09, 0.9)] * 8)[len(judged) - 1]], flows

    proposal = annotate.propose_lines(images, 0, judge=judge, top=3, progress=messages.append)
    assert proposal.judged is not None
    names = list(proposal.judged)
    # the best 3 by the lines alone, then the best of each kind not among them
    order = sorted(ghosts, key=lambda name: ghosts[name])
    kinds = {annotate.family(name) for name in order[:3]}
    others = [
        next(n for n in order if annotate.family(n) == k)
        for k in dict.fromkeys(annotate.family(n) for n in order)
        if k not in kinds
    ]
    assert names == [*order[:3], *others] and len(judged) == len(names)
    assert proposal.method == names[winner]
    np.testing.assert_array_equal(proposal.lines, judged[winner])
    assert proposal.dense is not None and float(proposal.dense.max()) == winner + 1
    assert len(messages) == 2 * len(names) and "candidate 2/" in messages[2]


def test_split_eyes_that_keep_different_candidates_are_judged_mixed_too() -> None:
    """Each eye keeps its own best candidate; their mix is judged on the whole drawings
    and kept only when it ghosts less in all than either candidate alone."""
    images = [np.hstack([_eye(h), _eye(h)]) for h in (10, 3, 14)]
    figures = {0: [(0.01, 0.0), (0.05, 0.0)], 1: [(0.05, 0.0), (0.01, 0.0)]}
    calls: list[int] = []

    def judge(lines: np.ndarray) -> tuple[list[tuple[float, float]], np.ndarray]:
        calls.append(lines.shape[1])
        mixed = [(0.03, 0.0), (0.04, 0.0)]  # worse in all than either alone (0.06)
        # (and so are the best candidates of the other kinds, judged after the first two)
        return figures.get(len(calls) - 1, mixed), np.zeros((3, 12, 32, 2), np.float32)

    proposal = annotate.propose_lines(images, 0, cut=64, judge=judge, top=2)
    assert proposal.judged is not None and len(calls) == len(proposal.judged)
    first, second = list(proposal.judged)[:2]  # each eye's best; the mix judged last
    assert f"{first}+{second}" in proposal.judged
    assert proposal.method in (first, second) and proposal.dense is not None
    assert np.sum([g for g, _ in proposal.judged[proposal.method]]) == pytest.approx(0.06)


def test_edge_lines_share_the_corners_and_follow_the_ink() -> None:
    closed = np.full((60, 100, 4), 255, np.uint8)
    cv2.line(closed, (10, 30), (90, 30), (0, 0, 0, 255), 3)
    wide = np.full((60, 100, 4), 255, np.uint8)
    cv2.ellipse(wide, (50, 30), (40, 20), 0, 0, 360, (0, 0, 0, 255), 3)
    lines = annotate.envelope_lines([closed, wide], 3)
    assert lines.shape == (2, 6, 2, 2)
    for drawing in lines:
        top, bottom = drawing[:3], drawing[3:]
        np.testing.assert_allclose(top[0, 0], bottom[0, 0])  # the left corner, shared
        np.testing.assert_allclose(top[-1, 1], bottom[-1, 1])  # the right corner
        assert (top[:, 1, 1][:-1] <= bottom[:, 1, 1][:-1]).all()
    # the ink's outer edges: the line's top at 28.5, the ellipse's top and bottom
    assert abs(lines[0, 1, 0, 1] - 28.5) < 1 and abs(lines[1, 1, 0, 1] - 8.5) < 1
    assert abs(lines[1, 4, 0, 1] - 52.5) < 1


def test_cropped_drawings_with_dense_correspondence(
    tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "tiny"
    annotate.export_drawings(load_artset(tiny_artset_path), folder, full_canvas=False)
    # one candidate judged by the dense step per part (the default judges three: slow);
    # its flows are the ones written, so the set's correspondence matches its lines
    argv = ["artset", "annotate", str(folder), "--candidates", "1"]
    assert main_within(600, argv) == 0
    captured = capsys.readouterr()
    assert "art set written" in captured.out and "check sheet" in captured.out
    assert "candidate 1/1" in captured.err
    assert _errors(folder) == []
    made = load_artset(folder)
    assert made.warnings == ()  # the written correspondence is the lines'
    assert all(part.flows is not None for part in made.drawn_parts)  # correspondence.npz
    assert float(render_reference(made, NEUTRAL, (64, 64))[..., 3].max()) > 0
    recording = tmp_path / "face.ifp"
    frames = np.tile(NEUTRAL, (6, 1))
    frames[3:, param_index("lip_lower")] = 0.8
    write_recording(recording, Recording.from_parameters(30.0, frames))
    render = ["render", str(recording), "--artset", str(folder), "-o", "null", "--size", "64x48"]
    assert main_within(300, render) == 0
    # measured training (the tiny set's names are not the bundled ones), in range
    for part in made.drawn_parts:
        assert np.isfinite(part.training_points).all()


def test_see_through_strokes_get_a_head_mask_and_a_fill(
    tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An artist's layers: an opaque head, eyes and mouths as strokes on transparency."""
    tiny = load_artset(tiny_artset_path)
    folder = tmp_path / "strokes"
    folder.mkdir()
    width, height = tiny.meta.canvas
    head = np.zeros((height, width, 4), np.uint8)
    head[16:-16, 16:-16] = (230, 200, 180, 255)
    write_png(folder / "head.png", head)
    for part, prefix, region in (
        (tiny.eyes, "eyes", tiny.layout.eyes),
        (tiny.mouths, "mouth", tiny.layout.mouth),
    ):
        for drawing in part.drawings:
            layer = np.zeros((height, width, 4), np.uint8)
            dark = drawing.image[..., :3].mean(axis=-1) < 100
            box = layer[region.y : region.y + region.height, region.x : region.x + region.width]
            box[dark] = (20, 20, 20, 255)
            write_png(folder / f"{prefix}_{drawing.name}.png", layer)
    assert main_within(600, ["artset", "annotate", str(folder), "--no-dense"]) == 0
    text = (folder / "artset.toml").read_text()
    assert 'mask = "annotate_head_mask.png"' in text and "fill = [230, 200, 180]" in text
    assert "crop = [" in text
    assert _errors(folder) == []


def test_existing_set_needs_force(tiny_artset_path: Path, tmp_path: Path) -> None:
    folder = tmp_path / "again"
    annotate.export_drawings(load_artset(tiny_artset_path), folder, full_canvas=False)
    (folder / "artset.toml").write_text("# mine\n")
    before = _files(folder)
    assert main_within(60, ["artset", "annotate", str(folder)]) == 2
    assert _files(folder) == before


@pytest.mark.parametrize("problem", ["empty", "no-mouths", "sizes", "unreadable", "head-size"])
def test_bad_input_is_one_line_exit_2_and_nothing_written(
    problem: str,
    tiny_artset_path: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder = tmp_path / problem
    folder.mkdir()
    if problem != "empty":
        annotate.export_drawings(load_artset(tiny_artset_path), folder, full_canvas=False)
    if problem == "no-mouths":
        for path in folder.glob("mouth_*.png"):
            path.unlink()
    elif problem == "sizes":
        write_png(folder / "eyes_extra.png", np.zeros((10, 12, 4), np.uint8))
    elif problem == "unreadable":
        (folder / "mouth_broken.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    elif problem == "head-size":
        write_png(folder / "head_small.png", np.zeros((10, 12, 4), np.uint8))
    before = _files(folder)
    assert main_within(60, ["artset", "annotate", str(folder)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("inkface: error: ")
    assert _files(folder) == before


@pytest.mark.parametrize(
    "option", [["--pupil-midpoint", "1,x"], ["--lines", "0"], ["--neutral-pupil", "nan,1"]]
)
def test_bad_options_are_one_line(
    option: list[str], tiny_artset_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "set"
    annotate.export_drawings(load_artset(tiny_artset_path), folder, full_canvas=False)
    before = _files(folder)
    assert main_within(60, ["artset", "annotate", str(folder), *option]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert _files(folder) == before


def test_split_eyes_when_the_eyes_have_a_gap(tmp_path: Path) -> None:
    mask = np.zeros((40, 100), bool)
    mask[10:20, 5:35] = True
    mask[10:20, 65:95] = True
    assert annotate.split_column(mask) == 50
    mask[14:16, 35:65] = True  # joined: no clear gap
    assert annotate.split_column(mask) is None


def test_measured_training_follows_the_ink() -> None:
    base = annotate.NAMED_TRAINING["mouths"]["neutral"]
    ref = annotate.MouthMeasure(width=100.0, top=40.0, bottom=50.0)
    wide_open = annotate.MouthMeasure(width=120.0, top=30.0, bottom=80.0)
    width, upper, lower = annotate.measured_mouth(base, ref, wide_open, ipd=100.0)
    assert width == pytest.approx(base[0] * 1.2, abs=1e-3)
    assert upper == pytest.approx(base[1] + 0.1, abs=1e-3)
    assert lower == pytest.approx(base[2] + 0.3, abs=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ink", "wavy", "monster", "blue", "sketch"])
def test_annotated_lines_ghost_within_0_01_of_the_hand_lines(name: str, tmp_path: Path) -> None:
    """The issue's quality target on the bundled sets (both sets' dense correspondence
    computed now, by the same code; about 15 min a set under load, more for the
    mouths' extra candidate)."""
    result = annotate.compare_with_hand(name, tmp_path)
    default = result["ghost_ink"]["default"]  # type: ignore[index]
    for part, entry in default.items():
        assert entry["difference"] <= 0.01, (part, entry)
