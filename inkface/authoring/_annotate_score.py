"""Choosing among the candidate line sets (docs/annotate.md, steps 4 and 5).

Every candidate's in-betweens by the lines alone are scored (``morph_ghost``, cheap);
the best few are judged by the real figure (``dense_judge``: their dense
correspondence, then the in-betweens as the renderers draw them, per eye when the eyes
are split) and the one with the least ghost kept (``propose_lines``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from inkface.authoring._annotate_drawings import Box
from inkface.authoring._annotate_ink import Lines, best_flow
from inkface.authoring._annotate_lines import MAX_PROPOSED, candidate_sets
from inkface.authoring.correspondence import extra_ink, ghost_excess, judging_mesh, part_flows
from inkface.receiver.artset import MAX_LINES, Drawing, Part, Region, split_eyes
from inkface.receiver.mapping import Blend, PartMapping
from inkface.receiver.reference import pixel_centres, premultiply, render_part, sample_bilinear
from inkface.receiver.warp import WarpTables, beier_neely

# -- proposing a part's lines -------------------------------------------------------------


@dataclass(frozen=True)
class Proposal:
    """A part's proposed control lines and how they were found."""

    lines: Lines  # (D, L, 2, 2)
    flows: tuple[str, ...]  # per drawing: the flow candidate kept ("reference" for it)
    proposed: int  # segments placed on the reference before the ones that did not carry
    method: str = "strokes"  # the candidate kept ("strokes", "outlines-1", ...; per side: "+")
    ghosts: dict[str, float] | None = None  # per candidate line set: ``morph_ghost``
    judged: dict[str, list[Figures]] | None = None  # per candidate judged: ``Judge``'s
    dense: npt.NDArray[np.float32] | None = None  # the kept lines' ``part_flows``, if known


Figures = tuple[float, float]
"""(ghost_ink, extra_ink) of a candidate's in-betweens after the dense step, one side."""
Judge = Callable[[Lines], tuple[list[Figures], npt.NDArray[np.float32]]]
"""A candidate's lines -> per side its ``Figures`` and the part's flows (``part_flows``)."""
DENSE_CANDIDATES = 3
"""Candidates judged by the dense step (``dense_judge``; which: ``shortlisted``)."""
GHOST_TIE = 0.001
"""Ghost figures this close are a tie: the lower ``extra_ink`` (double lines) wins."""


def propose_lines(
    images: list[npt.NDArray[np.uint8]],
    reference: int,
    budget: int = MAX_PROPOSED,
    cut: int | None = None,
    judge: Judge | None = None,
    top: int = DENSE_CANDIDATES,
    progress: Callable[[str], None] | None = None,
    edges: bool = True,
) -> Proposal:
    """Control lines for one part's drawings (same size), among ``candidate_sets``
    (the reference's strokes carried by the flows, its features' outlines matched, both
    together, the ink's edges). Without ``judge``, the candidate with the least
    ``morph_ghost`` (the lines alone) is kept; with it, ``top`` of them are judged
    (``shortlisted``; the dense step, slow: ``dense_judge``) and the one with the least
    ghost after it kept (a tie, ``GHOST_TIE``: the least extra ink). With ``cut`` (an x
    between two features apart, the eyes), each side keeps its own best candidate's
    lines, or, judged, their mix when it ghosts less in all. ``edges``: the ink's edges
    are a candidate (a part drawn as one feature, the mouth)."""
    picked = [
        None if k == reference else best_flow(images[reference], image)
        for k, image in enumerate(images)
    ]
    flows = [None if p is None else p[1] for p in picked]
    names = tuple("reference" if p is None else p[0] for p in picked)
    width = images[0].shape[1]
    spans = [(0, width)] if cut is None else [(0, cut), (cut, width)]
    candidates, proposed = candidate_sets(images, reference, flows, budget, spans, edges)
    candidates = {name: lines[:, :budget] for name, lines in candidates.items()}  # as kept
    ghosts = {
        name: morph_ghost(images, lines, spans)
        for name, lines in candidates.items()
        if lines.shape[1]
    }
    if not ghosts:
        return Proposal(candidates["strokes"], names, proposed, "strokes", {})
    figures = {name: float(np.mean(values)) for name, values in ghosts.items()}
    if judge is None:
        chosen = [min(ghosts, key=lambda name: ghosts[name][side]) for side in range(len(spans))]
        lines = _sides(candidates, chosen, spans, reference, budget)
        return Proposal(lines, names, proposed, "+".join(chosen), figures)
    judged, dense = _judged(ghosts, candidates, judge, top, progress)
    chosen = [_least_ghost({n: f[side] for n, f in judged.items()}) for side in range(len(spans))]
    if len(set(chosen)) > 1:  # each side's own lines (at most MAX_LINES in all)
        mixed = _sides(candidates, chosen, spans, reference, budget)
        method = "+".join(chosen)
        judged[method], dense[method] = _judge_one(judge, method, mixed, progress)
        candidates[method] = mixed
        chosen = [_least_total({n: judged[n] for n in (*dict.fromkeys(chosen), method)})]
    return Proposal(
        candidates[chosen[0]], names, proposed, chosen[0], figures, judged, dense[chosen[0]]
    )


def _least_total(judged: dict[str, list[Figures]]) -> str:
    """The option whose ghost summed over the sides is the least (a tie, within
    ``GHOST_TIE``: the least extra ink summed): the sides' own choices may not add up,
    since the dense correspondence of a mix is computed on the whole drawings."""
    totals = {n: (sum(g for g, _ in f), sum(e for _, e in f)) for n, f in judged.items()}
    return _least_ghost(totals)


def _judge_one(
    judge: Judge, name: str, lines: Lines, progress: Callable[[str], None] | None
) -> tuple[list[Figures], npt.NDArray[np.float32]]:
    if progress is not None:
        progress(f"{name}: dense correspondence")
    figures, flows = judge(lines)
    if progress is not None:
        shown = ", ".join(f"ghost {g:+.4f} extra {e:+.3f}" for g, e in figures)
        progress(f"{name}: {shown}")
    return figures, flows


def _sides(
    candidates: dict[str, Lines],
    chosen: list[str],
    spans: list[tuple[int, int]],
    reference: int,
    budget: int,
) -> Lines:
    """The lines of ``chosen[side]`` whose middle (in the reference) is in that side's
    span; one span: that candidate's lines, at most ``budget``."""
    if len(spans) == 1:
        return candidates[chosen[0]][:, :budget]
    kept = []
    for method, (x0, x1) in zip(chosen, spans, strict=True):
        lines = candidates[method]
        middle_x = lines[reference].mean(axis=1)[:, 0]
        kept.append(lines[:, (middle_x >= x0) & (middle_x < x1)])
    return np.concatenate(kept, axis=1)[:, :MAX_LINES]


def _judged(
    ghosts: dict[str, list[float]],
    candidates: dict[str, Lines],
    judge: Judge,
    top: int,
    progress: Callable[[str], None] | None,
) -> tuple[dict[str, list[Figures]], dict[str, npt.NDArray[np.float32]]]:
    """``judge``'s figures and flows for the candidates ``shortlisted``."""
    shortlist = shortlisted(ghosts, top)
    judged: dict[str, list[Figures]] = {}
    dense: dict[str, npt.NDArray[np.float32]] = {}
    for count, name in enumerate(shortlist, 1):
        label = f"candidate {count}/{len(shortlist)} ({name})"
        judged[name], dense[name] = _judge_one(judge, label, candidates[name], progress)
    return judged, dense


def shortlisted(ghosts: dict[str, list[float]], top: int) -> list[str]:
    """The candidates to judge: the best ``top`` (at least one) by ``morph_ghost``
    (every side's best first: ranked by their best rank on any side, then by the mean),
    and for a ``top`` above 1 the best of each kind (``family``) not among them (one
    asked for: the quickest dense choice, one judged): ``morph_ghost`` ranks lines
    of one kind well, but not one kind against another, since the dense step fixes
    different things for each (blue's mouths: the edges are the worst by it, the best
    after the dense step)."""
    sides = len(next(iter(ghosts.values())))
    ranks = {name: 0 for name in ghosts}
    for side in range(sides):
        for rank, name in enumerate(sorted(ghosts, key=lambda n: ghosts[n][side])):
            ranks[name] = rank if side == 0 else min(ranks[name], rank)
    order = sorted(ghosts, key=lambda n: (ranks[n], float(np.mean(ghosts[n]))))
    chosen = order[: max(top, 1)]
    for name in order if top > 1 else ():
        if family(name) not in {family(n) for n in chosen}:
            chosen.append(name)
    return chosen


def family(name: str) -> str:
    """A candidate's kind: ``outlines``, ``edges``, or ``both`` for the reference's
    strokes carried (``strokes``, and ``both-N``: strokes and outlines)."""
    kind = name.split("-")[0]
    return "both" if kind == "strokes" else kind


def _least_ghost(figures: dict[str, Figures]) -> str:
    """The candidate with the least ghost; among those within ``GHOST_TIE`` of it, the
    one with the least extra ink."""
    best = min(ghost for ghost, _ in figures.values())
    near = [name for name, (ghost, _) in figures.items() if ghost <= best + GHOST_TIE]
    return min(near, key=lambda name: (figures[name][1], figures[name][0]))


def morph_ghost(
    images: list[npt.NDArray[np.uint8]],
    lines: Lines,
    spans: list[tuple[int, int]] | None = None,
) -> list[float]:
    """Per column span (x0, x1) of the drawings (default: all of them), the mean
    ``ghost_excess`` over every pair of drawings of their in-between at alpha = 0.5 by the
    control lines alone (exact Beier-Neely): what the lines leave for the dense
    correspondence to fix (``inkface bench morph``'s ghost_ink, path exact)."""
    height, width = images[0].shape[:2]
    spans = spans or [(0, width)]
    centres = pixel_centres(width, height).reshape(-1, 2)
    textures = [premultiply(image) for image in images]
    figures: list[list[float]] = [[] for _ in spans]
    for i in range(len(images)):
        for j in range(i + 1, len(images)):
            middle_lines = 0.5 * (lines[i] + lines[j])
            halves = [
                sample_bilinear(
                    textures[k],
                    beier_neely(centres, middle_lines, lines[k]).reshape(height, width, 2),
                )
                for k in (i, j)
            ]
            middle = 0.5 * halves[0] + 0.5 * halves[1]
            ends = [textures[k].astype(np.float32) / 255 for k in (i, j)]
            for figure, (x0, x1) in zip(figures, spans, strict=True):
                figure.append(ghost_excess(middle[:, x0:x1], [e[:, x0:x1] for e in ends]))
    return [float(np.mean(f)) if f else 0.0 for f in figures]


# -- judging a candidate by the dense step -----------------------------------------------------


def as_part(
    name: str,
    region: Box,
    images: list[npt.NDArray[np.uint8]],
    lines: Lines,
    training: list[tuple[float, ...]],
    names: list[str] | None = None,
) -> Part:
    """A ``receiver.artset.Part`` of region-sized drawings with ``lines`` (D, L, 2, 2)."""
    drawings = tuple(
        Drawing(
            names[k] if names else str(k),
            image,
            np.ascontiguousarray(lines[k], dtype=np.float32),
            np.asarray(training[k], dtype=np.float64),
        )
        for k, image in enumerate(images)
    )
    points = np.stack([d.training for d in drawings])
    mapping = PartMapping(points, tuple(d.name for d in drawings), log_warnings=False)
    return Part(name, Region(*region), drawings, mapping)


def rendered_figures(part: Part) -> Figures:
    """(ghost_ink, extra_ink) of ``part`` as ``inkface bench morph`` reports them on its
    ``default`` path (what the renderers draw, its dense correspondence if it has one):
    the mean over every pair's in-between at alpha = 0.5, the "ink" blend."""
    tables = WarpTables.build(part, cache=False)
    count = len(part.drawings)
    pairs = []
    for i in range(count):
        for j in range(i + 1, count):
            blend = Blend(np.array([i, j, j]), np.array([0.5, 0.5, 0.0]), outside=False)
            middle = render_part(part, blend, "tables", tables, rule="ink")
            ends = [premultiply(part.drawings[k].image).astype(np.float32) / 255 for k in (i, j)]
            pairs.append((ghost_excess(middle, ends), extra_ink(middle, ends)))
    if not pairs:
        return 0.0, 0.0
    return float(np.mean([g for g, _ in pairs])), float(np.mean([e for _, e in pairs]))


def dense_judge(
    name: str,
    region: Box,
    images: list[npt.NDArray[np.uint8]],
    training: list[tuple[float, ...]],
    cut: int | None = None,
) -> Judge:
    """The ``Judge`` of one part: a candidate's dense correspondence (``part_flows``, as
    ``write_correspondence`` computes it) and its ``rendered_figures``, per side: the
    whole part, or with ``cut`` the split eyes' halves (screen left first, as the spans
    of ``propose_lines``: eye_right, eye_left)."""

    def judge(lines: Lines) -> tuple[list[Figures], npt.NDArray[np.float32]]:
        part = as_part(name, region, images, lines, training)
        flows = part_flows(part, mesh=judging_mesh(cut is not None))
        part = replace(part, flows=flows)
        if cut is None:
            return [rendered_figures(part)], flows
        eye_left, eye_right = split_eyes(part, cut)
        return [rendered_figures(eye_right), rendered_figures(eye_left)], flows

    return judge
