"""``python -m inkface.authoring.annotate SET...``: a bundled set's hand-placed lines
against the same drawings annotated from scratch (docs/annotate.md, "Against
hand-placed lines").
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from inkface.authoring._annotate_lines import MAX_PROPOSED
from inkface.authoring._annotate_score import DENSE_CANDIDATES
from inkface.authoring._annotate_write import file_name
from inkface.authoring.correspondence import write_correspondence
from inkface.protocol import write_atomic
from inkface.receiver.artset import MANIFEST, ArtSet, load_artset
from inkface.receiver.images import write_png


def to_stderr(message: str) -> None:
    print(f"annotate: {message}", file=sys.stderr, flush=True)


# -- the comparison with hand-placed lines (``python -m inkface.authoring.annotate``) ---------


def export_drawings(artset: ArtSet, folder: Path, full_canvas: bool = True) -> None:
    """Write ``artset``'s drawings as an annotate input folder, without its lines:
    ``head_NAME.png``, ``eyes_NAME.png``, ``mouth_NAME.png``; part drawings as
    canvas-sized layers (``full_canvas``) or cropped to their regions."""
    folder.mkdir(parents=True, exist_ok=True)
    width, height = artset.meta.canvas
    for head in artset.heads:
        stem = head.name if head.name.startswith("head") else f"head_{head.name}"
        write_png(folder / f"{file_name(stem)}.png", head.image, compress_level=1)
    layout = artset.layout
    for part, prefix, region in (
        (artset.eyes, "eyes", layout.eyes),
        (artset.mouths, "mouth", layout.mouth),
    ):
        for drawing in part.drawings:
            image = drawing.image
            if full_canvas:
                image = np.zeros((height, width, 4), np.uint8)
                image[region.y : region.y + region.height, region.x : region.x + region.width] = (
                    drawing.image
                )
            write_png(folder / f"{prefix}_{file_name(drawing.name)}.png", image, compress_level=1)


def compare_with_hand(
    name: str,
    work: Path,
    budget: int = MAX_PROPOSED,
    reuse: bool = False,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
) -> dict[str, object]:
    """``ghost_ink`` of a bundled set with its hand-placed lines against the same drawings
    annotated from scratch (exported without lines, as canvas-sized layers), both with
    their dense correspondence computed now by the same code (``inkface bench morph``'s
    ``ghost_figures``, per rendered part; lower is better). The annotated set is given
    the hand set's ``split_eyes``, so both render the same parts. ``reuse``: keep the
    sets an earlier call left in ``work`` (their correspondence included). The annotated
    eyes' sides choose their lines apart at the hand set's split (``top``: candidates
    judged by the dense step, ``annotate``'s)."""
    from inkface.authoring.annotate import annotate  # the entry imports this module
    from inkface.bench.morph import ghost_figures  # the benchmark, only for this report

    hand_dir, drawings_dir = work / f"{name}-hand", work / f"{name}-annotated"
    done = ".compared"  # written once a set's correspondence is computed by this code
    source = load_artset(name)
    if not (reuse and (hand_dir / done).is_file()):
        shutil.copytree(source.root, hand_dir, dirs_exist_ok=True)
        write_correspondence(load_artset(hand_dir))
        (hand_dir / done).write_text("")
    hand_set = load_artset(hand_dir)
    report: dict[str, object] = {}
    if not (reuse and (drawings_dir / done).is_file()):
        export_drawings(source, drawings_dir)
        split = hand_set.layout.split_eyes
        report = annotate(
            drawings_dir,
            force=True,
            split="no" if split is None else split,
            budget=budget,
            top=top,
            progress=progress,
        )
        (drawings_dir / done).write_text("")
    _split_like(drawings_dir / MANIFEST, hand_set.layout.split_eyes)
    hand = ghost_figures(hand_set)
    auto = ghost_figures(load_artset(drawings_dir))
    paths: dict[str, dict[str, dict[str, float]]] = {}
    for path in hand:
        paths[path] = {}
        for part in hand[path]:
            paths[path][part] = {
                "hand": hand[path][part],
                "annotate": auto[path][part],
                "difference": auto[path][part] - hand[path][part],
            }
    worst = max(entry["difference"] for entry in paths["default"].values())
    return {
        "artset": name,
        "ghost_ink": paths,
        "worst_difference_default": worst,
        "within_0.01": worst <= 0.01,
        "annotate": report.get("parts"),
    }


def _split_like(manifest: Path, split: int | None) -> None:
    """Give an annotated manifest ``split_eyes = split`` (or none), in its [layout]."""
    lines = [
        line for line in manifest.read_text().splitlines() if not line.startswith("split_eyes")
    ]
    if split is not None:
        at = next(i for i, line in enumerate(lines) if line.startswith("mouth = ["))
        lines.insert(at + 1, f"split_eyes = {split}")
    write_atomic(manifest, ("\n".join(lines) + "\n").encode("utf-8"), "manifest", durable=False)


def main(argv: list[str] | None = None) -> int:
    """``python -m inkface.authoring.annotate SET...``: ``compare_with_hand`` per set, one
    JSON object per line."""
    parser = argparse.ArgumentParser(
        prog="python -m inkface.authoring.annotate",
        description="ghost_ink of bundled sets: hand-placed lines vs inkface artset annotate",
    )
    parser.add_argument("sets", nargs="+", help="installed set names (ink, blue, wavy, monster)")
    parser.add_argument("--work", type=Path, help="keep the sets made here (default: a temp dir)")
    parser.add_argument("--lines", type=int, default=MAX_PROPOSED, help="annotate's --lines")
    parser.add_argument("--reuse", action="store_true", help="keep the sets made in --work")
    parser.add_argument(
        "--candidates", type=int, default=DENSE_CANDIDATES, help="annotate's --candidates"
    )
    parser.add_argument("--quick", action="store_true", help="annotate's --quick")
    args = parser.parse_args(argv)
    top = 0 if args.quick else args.candidates
    with tempfile.TemporaryDirectory(prefix="inkface-annotate-") as temp:
        work = args.work or Path(temp)
        work.mkdir(parents=True, exist_ok=True)
        for name in args.sets:
            result = compare_with_hand(name, work, args.lines, args.reuse, top, to_stderr)
            print(json.dumps(result), flush=True)
    return 0
