"""``inkface artset annotate DIR|FILE.ora|FILE.psd``: propose control lines, write a set.

This file knows how to turn a folder of drawings (or a layered file, read by
``inkface.authoring.layered``) into a complete art set: the regions, the training
points, the control lines, ``artset.toml``, the dense correspondence
(``inkface.authoring.correspondence``) and a check sheet (``inkface.authoring.preview``).
It knows nothing about the art-set format's rules (``receiver.artset`` loads what it
writes) nor about rendering. The conventions are in docs/annotate.md.

The control lines, per part (docs/annotate.md, "How the lines are proposed"):

1. the reference drawing is the one named ``neutral`` (else the first); every drawing
   is turned into its ink (``correspondence.stroke_image``) and a distance field of it;
2. the flow from the reference to every other drawing: OpenCV's DIS and DeepFlow on
   the ink's distance fields (smooth basins, so a stroke that moved far still pulls)
   and on the blurred ink; per drawing the candidate whose carried ink lands closest
   to the drawing's own ink, both ways (chamfer distance), is kept (``best_flow``);
3. candidate line sets (``candidate_sets``): segments along the reference's skeleton
   carried through the flows, kept where they land on ink and stay longer than
   ``MIN_LENGTH`` in every drawing (``carried_lines``); segments along the outlines of
   the reference's features, matched in each drawing through the flow, at the same
   fractions of arc length along the upper and lower chains (``outline_lines``: what
   carries an open eye onto a closed one); both together; and the top and bottom
   edges of each drawing's ink, corners shared (``envelope_lines``: what carries a
   closed mouth's lips onto an open mouth's; mouths only);
4. every candidate's in-betweens by the lines alone are scored (``morph_ghost``, the
   figure of ``inkface bench morph``, cheap); the best ``DENSE_CANDIDATES`` by it, and
   the best of each kind not among them (``shortlisted``), are judged by the real
   figure (``dense_judge``: their dense correspondence, then the in-betweens as the
   renderers draw them, per eye when the eyes are split) and the one with the least
   ghost kept (a tie: the least extra ink); when the split eyes keep
   different candidates, their mix is judged too and kept only if it ghosts less in
   all than either alone; the dense correspondence of what is kept is what is written.
   ``--quick`` keeps the best by the lines alone.

The modules (this one is the command and the public names):

- ``_annotate_drawings``: the input (a folder, a layered file), checked; regions,
  reference drawing, region-sized images;
- ``_annotate_training``: training points, named or measured from the ink;
- ``_annotate_ink``: ink masks, distance fields, the flows, skeletons and polylines;
- ``_annotate_lines``: the candidate line sets (step 3);
- ``_annotate_score``: scoring, judging and choosing them (step 4, ``propose_lines``);
- ``_annotate_plan``: everything the manifest will say (``plan_set``);
- ``_annotate_write`` and ``_annotate_sheet``: the files, the check sheet;
- ``_annotate_compare``: ``python -m inkface.authoring.annotate SET...`` against the
  hand-placed lines.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import cast

from inkface.authoring._annotate_compare import (
    compare_with_hand,
    export_drawings,
    main,
    to_stderr,
)
from inkface.authoring._annotate_drawings import (
    PARTS,
    AnnotateError,
    Drawings,
    Picture,
    check_drawings,
    find_region,
    from_layered,
    read_folder,
    reference_index,
)
from inkface.authoring._annotate_lines import (
    MAX_PROPOSED,
    MIN_LENGTH,
    candidate_sets,
    carried_lines,
    envelope_lines,
    outline_lines,
)
from inkface.authoring._annotate_plan import PartPlan, Plan, plan_set
from inkface.authoring._annotate_score import (
    DENSE_CANDIDATES,
    GHOST_TIE,
    Proposal,
    dense_judge,
    family,
    morph_ghost,
    propose_lines,
    rendered_figures,
    shortlisted,
)
from inkface.authoring._annotate_training import (
    NAMED_TRAINING,
    EyeMeasure,
    MouthMeasure,
    measure_eyes,
    measure_mouth,
    measured_mouth,
    split_column,
    training_points,
)
from inkface.authoring._annotate_write import SHEET, manifest_text, write_set
from inkface.protocol import check_output
from inkface.receiver.artset import MANIFEST, MAX_LINES

__all__ = [
    "DENSE_CANDIDATES",
    "GHOST_TIE",
    "MAX_PROPOSED",
    "MIN_LENGTH",
    "NAMED_TRAINING",
    "PARTS",
    "SHEET",
    "AnnotateError",
    "Drawings",
    "EyeMeasure",
    "MouthMeasure",
    "PartPlan",
    "Picture",
    "Plan",
    "Proposal",
    "annotate",
    "candidate_sets",
    "carried_lines",
    "check_drawings",
    "compare_with_hand",
    "configure",
    "dense_judge",
    "envelope_lines",
    "export_drawings",
    "family",
    "find_region",
    "main",
    "manifest_text",
    "measure_eyes",
    "measure_mouth",
    "measured_mouth",
    "morph_ghost",
    "outline_lines",
    "plan_set",
    "propose_lines",
    "read_folder",
    "reference_index",
    "rendered_figures",
    "run",
    "shortlisted",
    "split_column",
    "training_points",
    "write_set",
]

# -- the command ---------------------------------------------------------------------------------


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source",
        type=Path,
        metavar="DIR|FILE.ora|FILE.psd",
        help="a folder of drawings (head*.png, eyes_NAME.png, mouth_NAME.png) or a layered "
        "file; see docs/annotate.md",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="DIR",
        help="where the set goes (default: the folder itself; for a layered file, a folder "
        "beside it named after it)",
    )
    parser.add_argument("--force", action="store_true", help="replace an existing artset.toml")
    parser.add_argument("--name", help="the set's name (default: the output folder's name)")
    parser.add_argument(
        "--pupil-midpoint",
        metavar="X,Y",
        help="canvas pixels between the pupils (default: measured from the neutral eyes)",
    )
    parser.add_argument(
        "--neutral-pupil",
        metavar="X,Y",
        default="0.5,0.45",
        help="where the neutral face's pupil midpoint is in the camera frame (default 0.5,0.45)",
    )
    parser.add_argument(
        "--split-eyes",
        choices=("auto", "yes", "no"),
        default="auto",
        help="[layout] split_eyes: auto = when the eyes drawings have a clear gap between the eyes",
    )
    parser.add_argument(
        "--lines",
        type=int,
        default=MAX_PROPOSED,
        metavar="N",
        help=f"control lines proposed per part at most (default {MAX_PROPOSED})",
    )
    parser.add_argument(
        "--sheet", type=Path, metavar="PNG", help=f"check sheet (default OUT/{SHEET})"
    )
    parser.add_argument(
        "--no-dense",
        action="store_true",
        help="skip the dense correspondence (a quick look; the line candidate is chosen as "
        "with --quick)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="choose each part's line candidate by its in-betweens by the lines alone, not "
        "after the dense correspondence (much faster, often a little more ghosting)",
    )
    parser.add_argument(
        "--candidates",
        type=int,
        default=DENSE_CANDIDATES,
        metavar="N",
        help="line candidates per part judged after the dense correspondence: the best N by "
        "the lines alone, and the best of each kind not among them (default "
        f"{DENSE_CANDIDATES}; each costs about one dense correspondence of the part)",
    )
    parser.add_argument("--json", action="store_true", help="print the report as one JSON object")


def run(args: argparse.Namespace) -> int:
    report = annotate(
        args.source,
        args.output,
        force=args.force,
        name=args.name,
        pupil_midpoint=_pair(args.pupil_midpoint, "--pupil-midpoint"),
        neutral_pupil=_pair(args.neutral_pupil, "--neutral-pupil") or (0.5, 0.45),
        split=args.split_eyes,
        budget=args.lines,
        dense=not args.no_dense,
        sheet=args.sheet,
        top=0 if args.quick or args.no_dense else args.candidates,
        progress=to_stderr,
    )
    if args.json:
        print(json.dumps(report))
        return 0
    parts = cast(dict[str, dict[str, object]], report["parts"])
    summary = ", ".join(
        f"{name}: {info['lines']} lines, {len(cast(list[str], info['drawings']))} drawings"
        for name, info in parts.items()
    )
    print(f"{report['artset']}: art set written ({summary})")
    print(
        f"check sheet: {report['sheet']}; "
        f"check and adjust the lines in {report['artset']}/{MANIFEST}"
    )
    return 0


def _pair(text: str | None, option: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise AnnotateError(f"{option} {text!r} is not X,Y (two numbers)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise AnnotateError(f"{option} {text!r}: both numbers must be finite")
    return x, y


def annotate(
    source: Path,
    output: Path | None = None,
    *,
    force: bool = False,
    name: str | None = None,
    pupil_midpoint: tuple[float, float] | None = None,
    neutral_pupil: tuple[float, float] = (0.5, 0.45),
    split: str | int = "auto",
    budget: int = MAX_PROPOSED,
    dense: bool = True,
    sheet: Path | None = None,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
) -> dict[str, object]:
    """Read the drawings at ``source``, propose the set and write it (``write_set``).
    ``top``: line candidates judged by the dense step per part (0, or not ``dense``: the
    quick choice); ``progress``: told what is being done (the dense step takes minutes)."""
    if not 1 <= budget <= MAX_LINES:
        raise AnnotateError(f"--lines is {budget}, it must be 1..{MAX_LINES}")
    if not 0 <= top <= 16:
        raise AnnotateError(f"--candidates is {top}, it must be 0..16")
    layered = source.suffix.lower() in (".ora", ".psd") and not source.is_dir()
    target = output or (source.with_suffix("") if layered else source)
    if (target / MANIFEST).exists() and not force:
        raise AnnotateError(f"{target / MANIFEST} exists: give --force to replace it")
    if target.exists() and not target.is_dir():
        raise AnnotateError(f"cannot write art set {target}: it is a file, not a folder")
    if not target.parent.is_dir():
        raise AnnotateError(f"cannot write art set {target}: folder {target.parent} does not exist")
    if sheet is not None:
        check_output(sheet, "check sheet")
    if layered:
        drawings = from_layered(source)
    else:
        drawings = read_folder(source)
        if output is not None and output.resolve() != source.resolve():
            drawings = _without_files(drawings)
    plan = plan_set(
        drawings,
        name or target.resolve().name,
        pupil_midpoint=pupil_midpoint,
        neutral_pupil=neutral_pupil,
        split=split,
        budget=budget,
        top=top if dense else 0,  # no dense step at all: the quick choice
        progress=progress,
    )
    report = write_set(plan, target, source.name, dense=dense, sheet=sheet)
    if layered:
        report["source"] = "layered"
    return report


def _without_files(drawings: Drawings) -> Drawings:
    """The drawings as pictures to write (the set goes to another folder than theirs)."""

    def strip(pictures: tuple[Picture, ...]) -> tuple[Picture, ...]:
        return tuple(Picture(p.name, p.image) for p in pictures)

    return Drawings(
        drawings.source,
        strip(drawings.heads),
        {part: strip(pictures) for part, pictures in drawings.parts.items()},
    )


if __name__ == "__main__":
    raise SystemExit(main())
