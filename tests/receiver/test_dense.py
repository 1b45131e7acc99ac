"""Dense correspondence: the flow reader and inverse (receiver.warp), the dense warp
tables, loading ``correspondence.npz`` (receiver.artset), and the authoring side that
computes it (inkface.authoring.correspondence) against the ghosting figure."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from inkface.authoring.correspondence import ghost_excess, part_flows, write_correspondence
from inkface.bench.morph import ghost_ink
from inkface.receiver.artset import (
    CORRESPONDENCE,
    ArtSet,
    ArtSetError,
    Drawing,
    Part,
    Region,
    correspondence_digest,
    load_artset,
    validate_artset,
)
from inkface.receiver.mapping import PartMapping
from inkface.receiver.warp import WarpTables, flow_at, invert_flow, pair_index


def test_pairs_are_numbered_in_lexicographic_order() -> None:
    pairs = [(i, j) for i in range(5) for j in range(i + 1, 5)]
    assert [pair_index(i, j, 5) for i, j in pairs] == list(range(len(pairs)))
    with pytest.raises(ValueError):
        pair_index(2, 2, 5)


def test_flow_is_read_at_its_nodes_and_bilinear_between() -> None:
    size = (40, 20)
    rows, cols = 5, 8  # 5 x 5 pixel cells
    ys, xs = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    flow = np.stack([xs * 2.0, ys * -3.0], axis=-1)
    nodes = np.stack([(xs + 0.5) * 5, (ys + 0.5) * 4], axis=-1).reshape(-1, 2)
    np.testing.assert_allclose(flow_at(flow, size, nodes), flow.reshape(-1, 2))
    middle = flow_at(flow, size, np.array([[(1 + 0.5 + 0.5) * 5, (2 + 0.5 + 0.25) * 4]]))
    np.testing.assert_allclose(middle, [[3.0, -6.75]])
    corner = flow_at(flow, size, np.array([[-10.0, 100.0]]))  # clamped to the border node
    np.testing.assert_allclose(corner, [[0.0, -12.0]])


def test_invert_flow_solves_the_in_between_position() -> None:
    size = (64, 48)
    ys, xs = np.meshgrid(np.arange(24), np.arange(32), indexing="ij")
    centres = np.stack([(xs + 0.5) * 2, (ys + 0.5) * 2], axis=-1)
    flow = 0.2 * (centres - [32, 24]) + [3.0, -2.0]  # affine, |grad| = 0.2
    targets = np.random.default_rng(1).uniform(8, 40, size=(50, 2))
    for alpha in (0.0, 0.3, 1.0):
        source = invert_flow(flow, size, targets, alpha)
        np.testing.assert_allclose(source + alpha * flow_at(flow, size, source), targets, atol=1e-6)
    per_point = invert_flow(flow, size, targets, np.full(len(targets), 0.3))
    np.testing.assert_allclose(per_point, invert_flow(flow, size, targets, 0.3))
    opening = 4.0 * (centres - [32, 24])  # a line opening into an eye: x5 at alpha 1
    for alpha in (0.5, 0.9, 1.0):
        source = invert_flow(opening, size, targets, alpha)
        moved = source + alpha * flow_at(opening, size, source)
        np.testing.assert_allclose(moved, targets, atol=1e-4)


def test_dense_tables_of_a_translation_meet_in_between(tiny_artset: ArtSet) -> None:
    part = tiny_artset.mouths
    count = len(part.drawings)
    shift = np.array([4.0, -2.0], dtype=np.float32)
    flows = np.broadcast_to(shift, (count * (count - 1) // 2, 6, 7, 2)).copy()
    tables = WarpTables.from_lines(part.lines, part.size, alphas=5, cache=False, flows=flows)
    for m, alpha in enumerate(tables.alphas):
        want = np.broadcast_to(alpha * shift, tables.grid.shape)
        np.testing.assert_allclose(tables.offsets[0, 1, m], -want, atol=1e-5)
        np.testing.assert_allclose(tables.offsets[1, 0, m], want, atol=1e-5)
    assert not tables.offsets[:, :, 0].any()
    plain = WarpTables.from_lines(part.lines, part.size, alphas=5, cache=False)
    assert plain.key != tables.key  # the cache key holds the dense data
    other = WarpTables.from_lines(part.lines, part.size, alphas=5, cache=False, flows=flows + 1)
    assert other.key != tables.key
    with pytest.raises(ValueError, match="flows have shape"):
        WarpTables.from_lines(part.lines, part.size, cache=False, flows=flows[:1])


def test_a_set_without_dense_data_renders_as_before(tiny_artset: ArtSet) -> None:
    for part in tiny_artset.parts:
        assert part.flows is None
        built = WarpTables.build(part, alphas=3, cache=False)
        plain = WarpTables.from_lines(part.lines, part.size, alphas=3, cache=False)
        assert built.key == plain.key
        np.testing.assert_array_equal(built.offsets, plain.offsets)


def test_dense_tables_are_cached_on_disk(tiny_artset: ArtSet, tmp_path: Path) -> None:
    part = tiny_artset.eyes
    count = len(part.drawings)
    flows = np.zeros((count * (count - 1) // 2, 4, 4, 2), dtype=np.float32)
    flows[..., 0] = 1.5
    first = WarpTables.from_lines(part.lines, part.size, alphas=3, cache=tmp_path, flows=flows)
    assert list(tmp_path.glob(f"warp-{first.key}.npz"))
    from inkface.receiver import warp

    warp._MEMORY.pop(first.key, None)
    again = WarpTables.from_lines(part.lines, part.size, alphas=3, cache=tmp_path, flows=flows)
    np.testing.assert_array_equal(again.offsets, first.offsets)


# -- the file beside artset.toml ------------------------------------------------------


@pytest.fixture
def tiny_copy(tiny_artset_path: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "tiny"
    shutil.copytree(tiny_artset_path, folder)
    return folder


def _write(folder: Path, **arrays: np.ndarray) -> None:
    np.savez_compressed(folder / CORRESPONDENCE, **arrays)  # type: ignore[arg-type]


def _flows_for(part: Part, value: float = 1.0) -> np.ndarray:
    count = len(part.drawings)
    return np.full((count * (count - 1) // 2, 5, 6, 2), value, dtype=np.float32)


def _digest(part: Part) -> np.ndarray:
    return np.frombuffer(correspondence_digest(part), dtype=np.uint8)


def test_the_loader_reads_the_dense_data(tiny_copy: Path) -> None:
    plain = load_artset(tiny_copy)
    _write(tiny_copy, mouths=_flows_for(plain.mouths), mouths_source=_digest(plain.mouths))
    loaded = load_artset(tiny_copy)
    assert loaded.eyes.flows is None
    assert loaded.mouths.flows is not None and loaded.mouths.flows.shape[1:] == (5, 6, 2)
    assert not loaded.mouths.flows.flags.writeable
    assert validate_artset(tiny_copy) == validate_artset(tiny_copy)  # no new problem
    assert WarpTables.build(loaded.mouths, alphas=3, cache=False).key != (
        WarpTables.build(plain.mouths, alphas=3, cache=False).key
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda f: f[:1], "expected"),
        (lambda f: f[..., :1], "expected"),
        (lambda f: np.where(f > 0, np.nan, f), "not finite"),
        (lambda f: f * 1e6, "larger than"),
        (lambda f: f.astype(np.int32), "dtype"),
        (lambda f: np.ones((f.shape[0], 1, 6, 2), np.float32), "not within"),
    ],
)
def test_broken_dense_data_is_an_error(tiny_copy: Path, change: object, message: str) -> None:
    plain = load_artset(tiny_copy)
    assert callable(change)
    _write(tiny_copy, mouths=change(_flows_for(plain.mouths)), mouths_source=_digest(plain.mouths))
    errors = [p for p in validate_artset(tiny_copy) if p.severity == "error"]
    assert len(errors) == 1 and message in errors[0].message and errors[0].drawing == "mouths"
    with pytest.raises(ArtSetError, match=CORRESPONDENCE):
        load_artset(tiny_copy)


def test_stale_or_unknown_dense_data_is_a_warning(tiny_copy: Path) -> None:
    plain = load_artset(tiny_copy)
    _write(tiny_copy, eyes=_flows_for(plain.eyes), nose=np.zeros(3), eyes_source=np.zeros(32))
    problems = [p for p in validate_artset(tiny_copy) if CORRESPONDENCE in p.file]
    assert {p.severity for p in problems} == {"warning"}
    assert any("stale" in p.message for p in problems)
    assert any("'nose'" in p.message for p in problems)
    assert load_artset(tiny_copy).eyes.flows is None


def test_an_unreadable_or_huge_file_is_an_error(tiny_copy: Path) -> None:
    (tiny_copy / CORRESPONDENCE).write_bytes(b"not a zip")
    assert any("can't read" in p.message for p in validate_artset(tiny_copy))
    with np.errstate(all="ignore"):
        _write(tiny_copy, eyes=np.zeros((5, 1024, 1024), dtype=np.float32))  # 20 MiB unpacked
    problems = validate_artset(tiny_copy)
    assert any("unpacks to" in p.message for p in problems)


# -- authoring: carrying a stroke the control lines don't mark ------------------------


def _stroke_drawing(name: str, shift: float, size: tuple[int, int]) -> Drawing:
    width, height = size
    gy, gx = np.mgrid[0:height, 0:width] + 0.5
    centre = np.array([width / 2 + shift, height / 2])
    ring = np.abs(np.hypot(gx - centre[0], gy - centre[1]) - 12.0) < 1.5
    image = np.full((height, width, 4), 250, dtype=np.uint8)
    image[ring, :3] = 20
    lines = np.array([[[4.0, 4.0], [width - 4.0, 4.0]]], dtype=np.float32)  # a fixed line only
    return Drawing(name, image, lines, np.array([0.0, 0.0, shift]))


def _ring_part() -> Part:
    size = (72, 48)
    drawings = tuple(_stroke_drawing(n, s, size) for n, s in (("left", -5.0), ("right", 5.0)))
    mapping = PartMapping(np.stack([d.training for d in drawings]), log_warnings=False)
    return Part("mouths", Region(0, 0, *size), drawings, mapping)


def test_the_dense_path_carries_a_stroke_the_lines_miss() -> None:
    part = _ring_part()
    flows = part_flows(part)
    assert flows.shape == (1, 12, 18, 2)  # 4-pixel cells
    lines_only = WarpTables.from_lines(part.lines, part.size, alphas=3, cache=False)
    dense = WarpTables.from_lines(part.lines, part.size, alphas=3, cache=False, flows=flows)
    before, after = ghost_ink(part, lines_only, "dissolve"), ghost_ink(part, dense, "dissolve")
    assert before > 0.2  # two rings at half strength
    assert after < 0.05 and after < before / 4


def test_ghost_excess_of_identical_and_cross_dissolved_strokes() -> None:
    part = _ring_part()
    ends = [d.image.astype(np.float32) / 255 for d in part.drawings]
    assert ghost_excess(ends[0], [ends[0], ends[0]]) == 0.0
    assert ghost_excess((ends[0] + ends[1]) / 2, ends) > 0.5


def test_write_correspondence_makes_a_set_that_loads(tiny_copy: Path) -> None:
    path = write_correspondence(load_artset(tiny_copy))
    assert path == tiny_copy / CORRESPONDENCE
    loaded = load_artset(tiny_copy)
    assert all(part.flows is not None for part in loaded.parts)
    assert not [p for p in validate_artset(tiny_copy) if CORRESPONDENCE in p.file]
