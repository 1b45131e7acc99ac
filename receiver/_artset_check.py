"""Checking an art-set manifest: the one pass behind validate_artset and load_artset.

This file knows every rule of the format (listed in receiver/artset.py's docstring) and
reports each broken one as a Problem with the file, the drawing and the manifest line;
it knows nothing about warping or rendering. Private: use receiver.artset.
"""

from __future__ import annotations

import hashlib
import math
import os
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface.protocol import PARAMETERS, read_input
from inkface.receiver._artset_images import ImageChecks, _is_int
from inkface.receiver._artset_text import clip, shown, too_deep
from inkface.receiver._tomllines import TomlLines
from inkface.receiver.artset import (
    FORMAT,
    MAX_HEADS,
    MAX_LINES,
    MAX_MANIFEST_BYTES,
    MAX_NESTING,
    MAX_TOTAL_PIXELS,
    MAX_WARP_WORK,
    PART_INDICES,
    PART_K,
    PART_REGION,
    ArtSet,
    Drawing,
    Head,
    Layout,
    Meta,
    Part,
    Problem,
    Region,
    RenderLimits,
    split_eyes,
    split_lines,
)
from inkface.receiver.mapping import PartMapping

_DRAWING_KEYS = {"name", "image", "training", "lines", "crop", "fill"}
_EYE_SIDES = ("eye_left", "eye_right")
_KNOWN = {
    "": {"format", "meta", "layout", "heads", "eyes", "mouths", *_EYE_SIDES},
    "meta": {"name", "style", "author", "licence", "canvas", "description"},
    "layout": {"pupil_midpoint", "neutral_pupil", "eyes", "mouth", "split_eyes", *_EYE_SIDES},
    "heads": {"name", "image", "mask"},
    "eyes": _DRAWING_KEYS,
    "eye_left": _DRAWING_KEYS,
    "eye_right": _DRAWING_KEYS,
    "mouths": _DRAWING_KEYS,
}
_UNKNOWN_SHOWN = 10  # unknown keys reported one by one; the rest in one warning


class Loader(ImageChecks):
    """One pass over a manifest: parse, check, load images, collect problems."""

    def __init__(self, manifest: Path, limits: RenderLimits | None = None) -> None:
        self.manifest = manifest
        self.root = manifest.parent
        self.file = os.fspath(manifest)
        self.limits = limits or RenderLimits()
        self.problems: list[Problem] = []
        self.lines = TomlLines("")
        self.digest = hashlib.sha256()
        self.pixels_left = MAX_TOTAL_PIXELS

    def run(self) -> tuple[ArtSet | None, list[Problem]]:
        doc = self._read()
        if doc is None:
            return None, self.problems
        self._unknown_keys(doc)
        fmt = doc.get("format")
        if fmt != FORMAT:
            self.error(
                f"format is {shown(fmt)}, this reader knows format {FORMAT}",
                line=self.lines.key("", 0, "format"),
            )
        meta = self._meta(doc.get("meta"))
        eye_tables = self._eye_tables(doc)
        layout = self._layout(doc.get("layout"), meta.canvas if meta else None, eye_tables)
        heads = self._heads(doc.get("heads"), meta.canvas if meta else None, layout)
        drawn = [self._part(name, doc.get(name), layout) for name in (*eye_tables, "mouths")]
        errors = any(p.severity == "error" for p in self.problems)
        if errors or meta is None or layout is None or heads is None or None in drawn:
            return None, self.problems
        parts = [p for p in drawn if p is not None]
        drawn_eyes = None
        if layout.split_eyes is not None:  # a whole, valid eyes part: cut it in two
            drawn_eyes = parts[0]
            parts[:1] = self._split(drawn_eyes, layout.split_eyes)
        warnings = tuple(p for p in self.problems if p.severity == "warning")
        artset = ArtSet(
            meta,
            layout,
            heads,
            tuple(parts),
            self.root,
            self.digest.hexdigest(),
            warnings,
            drawn_eyes,
        )
        return artset, self.problems

    # -- reporting

    def error(self, message: str, drawing: str | None = None, line: int | None = None) -> None:
        self.problems.append(Problem(self.file, clip(message), drawing, line, "error"))

    def warn(self, message: str, drawing: str | None = None, line: int | None = None) -> None:
        self.problems.append(Problem(self.file, clip(message), drawing, line, "warning"))

    # -- sections

    def _read(self) -> dict[str, Any] | None:
        """The parsed manifest, or None (and a problem): read only if it is a regular file
        of at most MAX_MANIFEST_BYTES, parsed only if nested at most MAX_NESTING deep."""
        limit = f"{MAX_MANIFEST_BYTES // 2**20} MiB"
        try:
            size = os.stat(self.manifest).st_size
            if size > MAX_MANIFEST_BYTES:
                self.error(f"manifest is {size} bytes, the limit is {limit}")
                return None
            raw = read_input(self.manifest, "manifest", limit=MAX_MANIFEST_BYTES)
        except OSError as error:  # protocol.FileError / InputRefused: one line, the path
            self.error(f"can't read manifest: {error.strerror or error}")
            return None
        self.digest.update(raw)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as error:
            self.error(f"manifest is not UTF-8 ({error.reason} at byte {error.start})")
            return None
        deep = too_deep(text)
        if deep is not None:
            self.error(
                f"arrays and inline tables are nested more than {MAX_NESTING} deep, "
                f"the limit is {MAX_NESTING}",
                line=deep,
            )
            return None
        self.lines = TomlLines(text)
        try:
            return tomllib.loads(text)
        except RecursionError:  # too_deep should have caught it; never a traceback
            self.error(f"arrays and inline tables are nested too deep (limit {MAX_NESTING})")
            return None
        except tomllib.TOMLDecodeError as error:
            message = str(error)
            line = None
            if "(at line " in message:
                try:
                    line = int(message.split("(at line ")[1].split(",")[0])
                except ValueError:
                    line = None
            self.error(f"TOML syntax: {message}", line=line)
            return None

    def _unknown_keys(self, doc: dict[str, Any]) -> None:
        """A warning for each of the first few unknown keys, then one for all the rest."""
        unknown: list[tuple[str, str | None, int | None]] = []  # (key, drawing, line)
        for key in doc:
            if key not in _KNOWN[""]:
                unknown.append((shown(key), None, self.lines.key("", 0, key)))
        for table in ("meta", "layout"):
            if isinstance(doc.get(table), dict):
                for key in doc[table]:
                    if key not in _KNOWN[table]:
                        line = self.lines.key(table, 0, key)
                        unknown.append((f"[{table}].{shown(key)[1:-1]}", None, line))
        for table in ("heads", "eyes", *_EYE_SIDES, "mouths"):
            entries = doc.get(table)
            if isinstance(entries, list):
                for index, entry in enumerate(entries[: self.limits.max_drawings + 1]):
                    if isinstance(entry, dict):
                        for key in entry:
                            if key not in _KNOWN[table]:
                                line = self.lines.key(table, index, key)
                                unknown.append((shown(key), f"{table}[{index}]", line))
        for key, drawing, line in unknown[:_UNKNOWN_SHOWN]:
            self.warn(f"unknown key {key} (ignored)", drawing, line)
        if len(unknown) > _UNKNOWN_SHOWN:
            rest = unknown[_UNKNOWN_SHOWN:]
            self.warn(
                f"{len(rest)} more unknown keys (ignored), the first {rest[0][0]}",
                rest[0][1],
                rest[0][2],
            )

    def _meta(self, meta: object) -> Meta | None:
        line = self.lines.table("meta")
        if not isinstance(meta, dict):
            self.error("missing [meta] table", line=line)
            return None
        where: Callable[[str], int | None] = lambda key: self.lines.key("meta", 0, key)  # noqa: E731
        name = meta.get("name")
        if not isinstance(name, str) or not name.strip():
            self.error(
                f"[meta] name must be a non-empty string, got {shown(name)}", line=where("name")
            )
            name = ""
        texts = {}
        for key in ("style", "author", "licence"):
            value = meta.get(key, "")
            if not isinstance(value, str):
                self.error(f"[meta] {key} must be a string, got {shown(value)}", line=where(key))
                value = ""
            elif not value:
                self.warn(f"[meta] {key} is missing", line=line)
            texts[key] = value
        canvas = meta.get("canvas")
        if not _int_pair(canvas, positive=True):
            self.error(
                f"[meta] canvas must be [width, height], positive integers, got {shown(canvas)}",
                line=where("canvas"),
            )
            return None
        assert isinstance(canvas, list)
        width, height = int(canvas[0]), int(canvas[1])
        side = self.limits.max_side
        if max(width, height) > side:
            self.error(
                f"[meta] canvas {width}x{height} is larger than the renderer can draw: "
                f"at most {side} pixels per side ({self.limits.source})",
                line=where("canvas"),
            )
            return None
        return Meta(name, texts["style"], texts["author"], texts["licence"], (width, height))

    def _eye_tables(self, doc: dict[str, Any]) -> tuple[str, ...]:
        """The eye parts' tables: ("eyes",) for both eyes in one drawing, ("eye_left",
        "eye_right") for separate drawings ([layout] eye_left / eye_right); an error for
        a manifest that mixes the two."""
        layout = doc.get("layout")
        regions = layout if isinstance(layout, dict) else {}
        if not any(side in regions or side in doc for side in _EYE_SIDES):
            return ("eyes",)
        if not any(side in regions for side in _EYE_SIDES) and isinstance(layout, dict):
            side = next(s for s in _EYE_SIDES if s in doc)
            self.error(
                f"[[{side}]] drawings need [layout] eye_left and eye_right regions "
                "(and no [layout] eyes)",
                line=self.lines.table(side, 0),
            )
            return ("eyes",)
        if "eyes" in regions:
            self.error(
                "[layout] has eyes and eye_left/eye_right: give eyes (both eyes in one "
                "drawing) or eye_left and eye_right (one drawing per eye), not both",
                line=self.lines.key("layout", 0, "eyes"),
            )
            return ("eyes",)
        if "eyes" in doc:
            self.error(
                "[[eyes]] drawings in a set with [layout] eye_left/eye_right: draw the eyes "
                "together ([[eyes]]) or separately ([[eye_left]] and [[eye_right]]), not both",
                line=self.lines.table("eyes", 0),
            )
        return _EYE_SIDES

    def _layout(
        self, layout: object, canvas: tuple[int, int] | None, eye_tables: tuple[str, ...]
    ) -> Layout | None:
        if not isinstance(layout, dict):
            self.error("missing [layout] table", line=self.lines.table("layout"))
            return None
        where: Callable[[str], int | None] = lambda key: self.lines.key("layout", 0, key)  # noqa: E731
        points: dict[str, tuple[float, float]] = {}
        for key in ("pupil_midpoint", "neutral_pupil"):
            value = layout.get(key)
            if not _number_list(value, 2):
                self.error(
                    f"[layout] {key} must be 2 finite numbers, got {shown(value)}", line=where(key)
                )
                continue
            assert isinstance(value, list)
            points[key] = (float(value[0]), float(value[1]))
        if canvas and "pupil_midpoint" in points:
            px, py = points["pupil_midpoint"]
            if not (0 <= px <= canvas[0] and 0 <= py <= canvas[1]):
                self.warn(
                    f"[layout] pupil_midpoint {[px, py]} is off the {canvas[0]}x{canvas[1]} canvas",
                    line=where("pupil_midpoint"),
                )
        keys = ("eyes", "mouth") if eye_tables == ("eyes",) else (*_EYE_SIDES, "mouth")
        regions: dict[str, Region] = {}
        for key in keys:
            if key in _EYE_SIDES and key not in layout:
                other = next(s for s in _EYE_SIDES if s != key)
                self.error(
                    f"[layout] has {other} but no {key}: separate eyes need both regions "
                    "(or one eyes region for a drawing of both eyes)",
                    line=where(other),
                )
                continue
            region = self._region(key, layout.get(key), canvas, where(key))
            if region:
                regions[key] = region
        if len(points) < 2 or len(regions) < len(keys):
            return None
        eyes = regions.get("eyes") or _box(regions["eye_left"], regions["eye_right"])
        split = self._split_at(layout, eyes, eye_tables, where("split_eyes"))
        return Layout(
            points["pupil_midpoint"],
            points["neutral_pupil"],
            eyes,
            regions["mouth"],
            regions.get("eye_left"),
            regions.get("eye_right"),
            split,
        )

    def _split_at(
        self,
        layout: dict[str, Any],
        eyes: Region,
        eye_tables: tuple[str, ...],
        line: int | None,
    ) -> int | None:
        """[layout] split_eyes as an x in eyes-region pixels (true: the middle), or None."""
        value = layout.get("split_eyes", False)
        if value is False:
            return None
        if eye_tables != ("eyes",):
            self.error(
                "[layout] split_eyes cuts an [[eyes]] drawing of both eyes in two; this set "
                "draws eye_left and eye_right separately (remove split_eyes)",
                line=line,
            )
            return None
        if value is True:
            return eyes.width // 2
        if not _is_int(value):
            self.error(
                "[layout] split_eyes must be true, false or an integer x in eyes-region "
                f"pixels, got {shown(value)}",
                line=line,
            )
            return None
        assert isinstance(value, int)
        if not 0 < value < eyes.width:
            self.error(
                f"[layout] split_eyes = {value} is not inside the {eyes.width}-pixel-wide eyes "
                f"region: give 0 < x < {eyes.width} (region pixels), or true for the middle",
                line=line,
            )
            return None
        return value

    def _region(
        self, key: str, value: object, canvas: tuple[int, int] | None, line: int | None
    ) -> Region | None:
        if not (isinstance(value, list) and len(value) == 4 and all(_is_int(v) for v in value)):
            self.error(
                f"[layout] {key} must be [x, y, width, height] integers, got {shown(value)}",
                line=line,
            )
            return None
        x, y, w, h = (int(v) for v in value)
        if w <= 0 or h <= 0:
            self.error(f"[layout] {key} region has size {w}x{h}; both must be > 0", line=line)
            return None
        if canvas and (x < 0 or y < 0 or x + w > canvas[0] or y + h > canvas[1]):
            self.error(
                f"[layout] {key} region [{x}, {y}, {w}, {h}] is off the "
                f"{canvas[0]}x{canvas[1]} canvas "
                f"(spans x {x}..{x + w}, y {y}..{y + h})",
                line=line,
            )
            return None
        return Region(x, y, w, h)

    def _entries(self, table: str, value: object) -> list[dict[str, Any]] | None:
        if value is None:
            self.error(f"no [[{table}]] drawings (at least 1 needed, 3 or more expected)")
            return None
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.error(
                f"{table} must be an array of tables ([[{table}]])",
                line=self.lines.key("", 0, table),
            )
            return None
        if not value:
            self.error(f"no [[{table}]] drawings (at least 1 needed)")
            return None
        cap = MAX_HEADS if table == "heads" else self.limits.max_drawings
        if len(value) > cap:
            why = "" if table == "heads" else f", one texture layer each ({self.limits.source})"
            self.error(
                f"{len(value)} [[{table}]] drawings, at most {cap}{why}",
                line=self.lines.table(table, 0),
            )
            return None
        return value

    def _names(self, table: str, entries: list[dict[str, Any]]) -> list[str]:
        names: list[str] = []
        seen: dict[str, int] = {}
        for index, entry in enumerate(entries):
            name = entry.get("name")
            line = self.lines.key(table, index, "name")
            if not isinstance(name, str) or not name:
                self.error(
                    f"name must be a non-empty string, got {shown(name)}", f"{table}[{index}]", line
                )
                name = f"#{index}"
            elif name in seen:
                self.error(
                    f"duplicate name {shown(name)} (also {table}[{seen[name]}])",
                    f"{table}[{index}]",
                    line,
                )
            seen.setdefault(name, index)
            names.append(name)
        return names

    def _heads(
        self, value: object, canvas: tuple[int, int] | None, layout: Layout | None
    ) -> tuple[Head, ...] | None:
        entries = self._entries("heads", value)
        if entries is None:
            return None
        names = self._names("heads", entries)
        heads: list[Head] = []
        for index, (entry, name) in enumerate(zip(entries, names, strict=True)):
            label = f"heads {shown(name)}"
            image = self._image("heads", index, label, entry, canvas, "the canvas")
            if image is not None and "mask" in entry:
                image = self._mask(index, label, entry, image)
                if image is not None:
                    image.flags.writeable = False
            if image is None:
                continue
            if layout:
                self._check_feathering(
                    image, layout, label, self.lines.key("heads", index, "image")
                )
            heads.append(Head(name, image))
        return tuple(heads) if len(heads) == len(entries) else None

    def _part(self, table: str, value: object, layout: Layout | None) -> Part | None:
        entries = self._entries(table, value)
        if entries is None:
            return None
        region = getattr(layout, PART_REGION[table]) if layout else None
        names = self._names(table, entries)
        drawings: list[Drawing] = []
        line_count: tuple[int, str] | None = None
        for index, (entry, name) in enumerate(zip(entries, names, strict=True)):
            label = f"{table} {shown(name)}"
            size = (region.width, region.height) if region else None
            image = self._image(
                table, index, label, entry, size, f"the {PART_REGION[table]} region"
            )
            training = self._training(table, index, label, entry.get("training"))
            lines = self._control_lines(table, index, label, entry.get("lines"), size)
            if lines is not None:
                if line_count is None:
                    line_count = (len(lines), name)
                elif len(lines) != line_count[0]:
                    self.error(
                        f"has {len(lines)} control lines, "
                        f"{table} {shown(line_count[1])} has {line_count[0]} "
                        "(every drawing of a part needs the same lines in the same order)",
                        label,
                        self.lines.key(table, index, "lines"),
                    )
            if image is not None and training is not None and lines is not None:
                drawings.append(Drawing(name, image, lines, training))
        if len(entries) < 3:
            self.warn(
                f"only {len(entries)} [[{table}]] drawing(s); 3 or more are expected "
                "(the mapping falls back to 1-D interpolation or the nearest drawing)",
                line=self.lines.table(table, 0),
            )
        if line_count is not None and line_count[0] == 0:
            self.warn(
                f"{table} drawings have no control lines; in-betweens will cross-fade",
                line=self.lines.table(table, 0),
            )
        if line_count is not None and not self._warp_work(table, len(entries), line_count[0]):
            return None
        if len(drawings) != len(entries) or region is None:
            return None
        mapping = PartMapping(
            np.stack([d.training for d in drawings]), tuple(names), log_warnings=False
        )
        for message in mapping.warnings:
            if len(entries) >= 3:  # the < 3 case was reported above
                self.warn(f"training points: {message}", line=self.lines.table(table, 0))
        return Part(table, region, tuple(drawings), mapping)

    def _split(self, eyes: Part, at: int) -> tuple[Part, Part]:
        """(eye_left, eye_right) cut from the eyes part at x = ``at`` (``split_eyes``), with
        a warning for a half without control lines and for lines crossing the cut."""
        line = self.lines.key("layout", 0, "split_eyes")
        inside = split_lines(eyes, at)
        crossing = np.flatnonzero(~inside["eye_left"] & ~inside["eye_right"])
        if crossing.size and eyes.lines.shape[1]:
            more = ", ..." if crossing.size > 8 else ""
            numbers = ", ".join(str(n) for n in crossing[:8]) + more
            self.warn(
                f"{crossing.size} control line(s) of the eyes drawings cross split_eyes at "
                f"x = {at} and drive neither eye (lines {numbers})",
                line=line,
            )
        halves = split_eyes(eyes, at)
        for half in halves:
            if eyes.lines.shape[1] and not inside[half.name].any():
                self.warn(
                    f"the {half.name} half of the eyes drawings (x {half.region.x - eyes.region.x}"
                    f"..{half.region.x - eyes.region.x + half.region.width}) has no control "
                    "lines; its in-betweens will cross-fade",
                    line=line,
                )
            for message in half.mapping.warnings:
                if len(eyes.drawings) >= 3:
                    self.warn(f"{half.name} training points: {message}", line=line)
        return halves

    def _warp_work(self, table: str, drawings: int, lines: int) -> bool:
        """False (and an error) when the part's warp tables would take too long to build."""
        work = drawings * (drawings - 1) * lines
        if work <= MAX_WARP_WORK:
            return True
        self.error(
            f"{drawings} drawings with {lines} control lines each need {work} line pairs "
            f"of warp tables (drawings x (drawings - 1) x lines), at most {MAX_WARP_WORK}: "
            "use fewer drawings or fewer lines",
            line=self.lines.table(table, 0),
        )
        return False

    def _training(
        self, table: str, index: int, label: str, value: object
    ) -> npt.NDArray[np.float64] | None:
        k = PART_K[table]
        line = self.lines.key(table, index, "training")
        if not _number_list(value, k):
            got = f"{len(value)} values" if isinstance(value, list) else repr(value)
            self.error(
                f"training must be {k} finite numbers ({_training_names(table)}), got {got}",
                label,
                line,
            )
            return None
        assert isinstance(value, list)
        training = np.array(value, dtype=np.float64)
        specs = [PARAMETERS[i] for i in PART_INDICES[table]]
        for spec, number in zip(specs, training, strict=True):
            if not spec.low <= number <= spec.high:
                self.warn(
                    f"training {spec.name} = {number:g} is outside its range "
                    f"{spec.low:g}..{spec.high:g} {spec.unit}",
                    label,
                    line,
                )
        training.flags.writeable = False
        return training

    def _control_lines(
        self, table: str, index: int, label: str, value: object, size: tuple[int, int] | None
    ) -> npt.NDArray[np.float32] | None:
        key_line = self.lines.key(table, index, "lines")
        if not isinstance(value, list):
            self.error(
                f"lines must be a list of [[x0, y0], [x1, y1]] segments, got {shown(value)}",
                label,
                key_line,
            )
            return None
        if len(value) > MAX_LINES:
            self.error(
                f"has {len(value)} control lines, at most {MAX_LINES} "
                "(the warp tables' memory and time grow with them)",
                label,
                key_line,
            )
            return None
        ok = True
        stray: list[tuple[int, int | None, bool]] = []  # (line number, manifest line, far)
        for number, segment in enumerate(value):
            line = self.lines.item(table, index, "lines", number)
            if not (
                isinstance(segment, list)
                and len(segment) == 2
                and all(_number_list(p, 2) for p in segment)
            ):
                self.error(
                    f"control line {number} must be [[x0, y0], [x1, y1]] finite numbers, "
                    f"got {shown(segment)}",
                    label,
                    line,
                )
                ok = False
                continue
            (x0, y0), (x1, y1) = segment
            if math.hypot(x1 - x0, y1 - y0) < 1e-3:
                self.error(
                    f"control line {number} has zero length (P = Q = {[x0, y0]})", label, line
                )
                ok = False
            if size and _off_drawing(segment, size, 0.5):
                stray.append((number, line, _off_drawing(segment, size, 0.25 * max(size))))
        if stray:
            self._stray_lines(stray, label, size, len(value))
            ok = ok and not any(far for _, _, far in stray)
        if not ok:
            return None
        lines = np.array(value, dtype=np.float32).reshape(len(value), 2, 2)
        lines.flags.writeable = False
        return lines

    def _stray_lines(
        self,
        stray: list[tuple[int, int | None, bool]],
        label: str,
        size: tuple[int, int] | None,
        total: int,
    ) -> None:
        """One problem per drawing for control lines off the drawing: an error when an
        endpoint is farther out than a quarter of the drawing (surely wrong coordinates)."""
        assert size is not None
        numbers = ", ".join(str(n) for n, _, _ in stray[:8]) + (", ..." if len(stray) > 8 else "")
        far = any(f for _, _, f in stray)
        message = (
            f"{len(stray)} of {total} control lines leave the {size[0]}x{size[1]} drawing "
            f"(lines {numbers})"
        )
        if far:
            self.error(
                message + "; control lines are in the drawing's own pixels (canvas coordinates "
                "minus the region's x, y)",
                label,
                stray[0][1],
            )
        else:
            self.warn(message, label, stray[0][1])


def _off_drawing(segment: list[list[float]], size: tuple[int, int], margin: float) -> bool:
    """True when an endpoint lies more than ``margin`` pixels outside [0, W] x [0, H]."""
    return not all(
        -margin <= x <= size[0] + margin and -margin <= y <= size[1] + margin for x, y in segment
    )


def _training_names(table: str) -> str:
    return ", ".join(PARAMETERS[i].name for i in PART_INDICES[table])


def _box(first: Region, second: Region) -> Region:
    """The smallest region holding both."""
    x0, y0 = min(first.x, second.x), min(first.y, second.y)
    x1 = max(first.x + first.width, second.x + second.width)
    y1 = max(first.y + first.height, second.y + second.height)
    return Region(x0, y0, x1 - x0, y1 - y0)


def _int_pair(value: object, positive: bool = False) -> bool:
    return (
        isinstance(value, list)
        and len(value) == 2
        and all(_is_int(v) and (not positive or v > 0) for v in value)
    )


def _finite(value: object) -> bool:
    """A TOML number usable as a float: finite, and an integer within TOML's 64 bits
    (tomllib accepts any length; float() of a 400-digit one is an OverflowError)."""
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return -(2**63) <= value < 2**63
    return isinstance(value, float) and math.isfinite(value)


def _number_list(value: object, count: int) -> bool:
    return isinstance(value, list) and len(value) == count and all(_finite(v) for v in value)
