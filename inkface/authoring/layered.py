"""Layered drawings for ``inkface artset annotate``: OpenRaster (.ora) and Photoshop (.psd).

This file knows how to read the layers of an .ora file (a zip of PNGs and ``stack.xml``;
read here with the standard library, bounded and without DTDs or entities) and of a .psd
file (through ``psd-tools``, the ``authoring`` extra), how to write an .ora file, and
how layer names say which part and drawing a layer is (docs/annotate.md, "Layered
files"); it knows nothing about control lines or art sets.

Naming: a layer inside a group named ``eyes`` / ``eye``, ``mouths`` / ``mouth`` or
``heads`` / ``head`` (at any depth) is a drawing of that part, named by the layer; outside
such groups a layer named ``eyes/NAME``, ``eyes_NAME``, ``eye_NAME``, ``mouth_NAME``,
``mouths/NAME`` (``/``, ``_``, ``-`` or a space) is that part's drawing NAME, and a layer
named ``head`` or ``head...`` is a head. Hidden layers count; other layers (a sketch, a
background) are ignored and listed.
"""

from __future__ import annotations

import io
import os
import re
import struct
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final
from xml.etree import ElementTree

import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError, write_atomic
from inkface.receiver.images import MAX_PNG_BYTES, decode_png, encode_png

__all__ = [
    "MAX_LAYERS",
    "MAX_SIDE",
    "Layer",
    "LayerError",
    "Layered",
    "classify",
    "read_layered",
    "read_ora",
    "read_psd",
    "write_ora",
]

MAX_SIDE: Final = 4096
"""Canvas pixels per side at most (the art-set format's ceiling)."""
MAX_LAYERS: Final = 256
"""Layers (and groups) in one file at most."""
MAX_FILE_BYTES: Final = 512 * 2**20
"""A layered file, and an .ora's members unpacked together, at most this many bytes."""
MAX_STACK_BYTES: Final = 2**20
"""``stack.xml`` at most this many bytes."""
MAX_DEPTH: Final = 16
"""Groups nested at most this deep."""

PART_GROUPS = {"eyes": "eyes", "eye": "eyes", "mouths": "mouths", "mouth": "mouths"}
HEAD_GROUPS = {"heads", "head"}
_NAMED = re.compile(r"^(eyes|eye|mouths|mouth)[/_\- ]+(.+)$", re.IGNORECASE)


class LayerError(InkfaceError):
    """A layered file can't be read (a one-line message naming the file)."""


@dataclass(frozen=True, eq=False)
class Layer:
    """One pixel layer: the names of the groups holding it (outermost first), its name,
    its pixels placed on the canvas ((H, W, 4) uint8 RGBA, straight alpha) and whether
    it is shown."""

    groups: tuple[str, ...]
    name: str
    image: npt.NDArray[np.uint8]
    visible: bool = True


@dataclass(frozen=True, eq=False)
class Layered:
    """A layered file sorted into parts: (name, canvas-sized RGBA) per drawing, in the
    file's order from the bottom up, and the layers that were ignored."""

    canvas: tuple[int, int]
    heads: list[tuple[str, npt.NDArray[np.uint8]]] = field(default_factory=list)
    eyes: list[tuple[str, npt.NDArray[np.uint8]]] = field(default_factory=list)
    mouths: list[tuple[str, npt.NDArray[np.uint8]]] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)


def role(layer: Layer) -> tuple[str, str] | None:
    """("heads" | "eyes" | "mouths", drawing name) for a layer, or None (see the docstring)."""
    for group in reversed(layer.groups):
        key = group.strip().lower()
        if key in PART_GROUPS:
            return PART_GROUPS[key], _strip_prefix(layer.name)
        if key in HEAD_GROUPS:
            return "heads", layer.name.strip()
    name = layer.name.strip()
    named = _NAMED.match(name)
    if named:
        return PART_GROUPS[named.group(1).lower()], named.group(2).strip()
    if name.lower().startswith("head"):
        return "heads", name
    return None


def _strip_prefix(name: str) -> str:
    named = _NAMED.match(name.strip())
    return named.group(2).strip() if named else name.strip()


def classify(canvas: tuple[int, int], layers: Iterable[Layer]) -> Layered:
    """The layers sorted into heads, eyes and mouths (``role``)."""
    out = Layered(canvas)
    for layer in layers:
        found = role(layer)
        if found is None:
            out.ignored.append("/".join((*layer.groups, layer.name)))
            continue
        part, name = found
        getattr(out, part).append((name, layer.image))
    return out


def read_layered(path: str | os.PathLike[str]) -> Layered:
    """The drawings of an .ora or .psd file (by its suffix)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".ora":
        return classify(*read_ora(path))
    if suffix == ".psd":
        return classify(*read_psd(path))
    raise LayerError(f"{path}: not an .ora or .psd file")


# -- OpenRaster ----------------------------------------------------------------------------


def read_ora(path: str | os.PathLike[str]) -> tuple[tuple[int, int], list[Layer]]:
    """(canvas, layers bottom-up) of an OpenRaster file; LayerError if it is not one or
    breaks a limit (sizes, layer count, nesting; a DTD or entity in stack.xml)."""
    where = os.fspath(path)
    _check_size(path)
    try:
        with zipfile.ZipFile(path) as archive:
            infos = {info.filename: info for info in archive.infolist()}
            if len(infos) > 4 * MAX_LAYERS:
                raise LayerError(f"{where}: {len(infos)} files in the archive, too many")
            if sum(info.file_size for info in infos.values()) > MAX_FILE_BYTES:
                raise LayerError(f"{where}: unpacks to more than {MAX_FILE_BYTES} bytes")
            if "stack.xml" not in infos:
                raise LayerError(f"{where}: no stack.xml: not an OpenRaster file")
            if infos["stack.xml"].file_size > MAX_STACK_BYTES:
                raise LayerError(f"{where}: stack.xml is larger than {MAX_STACK_BYTES} bytes")
            root = _parse_stack(archive.read("stack.xml"), where)
            canvas = _canvas(root, where)
            stack = root.find("stack")
            if stack is None:
                raise LayerError(f"{where}: stack.xml has no <stack>")
            layers: list[Layer] = []
            _read_stack(archive, infos, stack, (), canvas, layers, where, 0)
    except zipfile.BadZipFile as error:
        raise LayerError(f"{where}: not an OpenRaster file ({error})") from None
    layers.reverse()  # stack.xml lists the top layer first
    return canvas, layers


def _check_size(path: str | os.PathLike[str]) -> None:
    size = os.stat(path).st_size
    if size > MAX_FILE_BYTES:
        raise LayerError(f"{os.fspath(path)}: {size} bytes, more than {MAX_FILE_BYTES}")


def _parse_stack(data: bytes, where: str) -> ElementTree.Element:
    if b"<!DOCTYPE" in data.upper() or b"<!ENTITY" in data.upper():
        raise LayerError(f"{where}: stack.xml has a DTD or entities, which are not allowed")
    try:
        return ElementTree.fromstring(data)
    except ElementTree.ParseError as error:
        raise LayerError(f"{where}: stack.xml is not XML ({error})") from None


def _int(element: ElementTree.Element, key: str, default: int | None, where: str) -> int:
    value = element.get(key)
    if value is None:
        if default is None:
            raise LayerError(f"{where}: stack.xml <{element.tag}> has no {key}")
        return default
    try:
        return int(float(value))
    except ValueError:
        raise LayerError(f"{where}: stack.xml {key}={value!r} is not a number") from None


def _canvas(root: ElementTree.Element, where: str) -> tuple[int, int]:
    if root.tag != "image":
        raise LayerError(f"{where}: stack.xml's root is <{root.tag}>, not <image>")
    width, height = _int(root, "w", None, where), _int(root, "h", None, where)
    if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        raise LayerError(f"{where}: canvas {width}x{height}, each side must be 1..{MAX_SIDE}")
    return width, height


def _read_stack(
    archive: zipfile.ZipFile,
    infos: dict[str, zipfile.ZipInfo],
    stack: ElementTree.Element,
    groups: tuple[str, ...],
    canvas: tuple[int, int],
    layers: list[Layer],
    where: str,
    depth: int,
) -> None:
    if depth > MAX_DEPTH:
        raise LayerError(f"{where}: groups nested more than {MAX_DEPTH} deep")
    for child in stack:
        if len(layers) >= MAX_LAYERS:
            raise LayerError(f"{where}: more than {MAX_LAYERS} layers")
        name = child.get("name", "")
        if child.tag == "stack":
            _read_stack(archive, infos, child, (*groups, name), canvas, layers, where, depth + 1)
        elif child.tag == "layer":
            source = child.get("src", "")
            if source not in infos:
                raise LayerError(f"{where}: layer {name!r}: no file {source!r} in the archive")
            if infos[source].file_size > MAX_PNG_BYTES:
                raise LayerError(f"{where}: layer {name!r} is larger than {MAX_PNG_BYTES} bytes")
            pixels = decode_png(archive.read(source), f"{where}:{source}")
            x, y = _int(child, "x", 0, where), _int(child, "y", 0, where)
            visible = child.get("visibility", "visible") != "hidden"
            layers.append(Layer(groups, name, _placed(pixels, x, y, canvas), visible))


def _placed(
    pixels: npt.NDArray[np.uint8], x: int, y: int, canvas: tuple[int, int]
) -> npt.NDArray[np.uint8]:
    """``pixels`` put on a transparent canvas with their top-left corner at (x, y)."""
    width, height = canvas
    out = np.zeros((height, width, 4), dtype=np.uint8)
    h, w = pixels.shape[:2]
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, width), min(y + h, height)
    if x1 > x0 and y1 > y0:
        out[y0:y1, x0:x1] = pixels[y0 - y : y1 - y, x0 - x : x1 - x]
    return out


def write_ora(
    path: str | os.PathLike[str],
    canvas: tuple[int, int],
    layers: Iterable[Layer],
) -> None:
    """Write an OpenRaster file of ``layers`` (bottom-up; canvas-sized, each stored cropped
    to its visible pixels) with their groups, atomically."""
    ordered = list(layers)
    width, height = canvas
    tree = ElementTree.Element("image", {"version": "0.0.3", "w": str(width), "h": str(height)})
    top = ElementTree.SubElement(tree, "stack")
    groups: dict[tuple[str, ...], ElementTree.Element] = {(): top}
    files: dict[str, bytes] = {}
    merged = np.zeros((height, width, 4), dtype=np.float64)
    for index, layer in enumerate(reversed(ordered)):  # stack.xml: top layer first
        parent = _group(groups, layer.groups)
        alpha = layer.image[..., 3] > 0
        rows, cols = np.flatnonzero(alpha.any(axis=1)), np.flatnonzero(alpha.any(axis=0))
        y0, x0 = (int(rows[0]), int(cols[0])) if rows.size else (0, 0)
        y1, x1 = (int(rows[-1]) + 1, int(cols[-1]) + 1) if rows.size else (1, 1)
        source = f"data/layer{index:03d}.png"
        files[source] = encode_png(layer.image[y0:y1, x0:x1])
        attributes = {
            "name": layer.name,
            "src": source,
            "x": str(x0),
            "y": str(y0),
            "visibility": "visible" if layer.visible else "hidden",
            "opacity": "1.0",
        }
        ElementTree.SubElement(parent, "layer", attributes)
    for layer in ordered:  # bottom-up "over", for mergedimage.png
        if layer.visible:
            a = layer.image[..., 3:4] / 255.0
            merged[..., :3] = layer.image[..., :3] / 255.0 * a + merged[..., :3] * (1 - a)
            merged[..., 3:4] = a + merged[..., 3:4] * (1 - a)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("mimetype", "image/openraster", compress_type=zipfile.ZIP_STORED)
        archive.writestr("stack.xml", ElementTree.tostring(tree, encoding="utf-8"))
        for name, data in files.items():
            archive.writestr(name, data)
        archive.writestr(
            "mergedimage.png", encode_png(np.floor(merged * 255 + 0.5).astype(np.uint8))
        )
    write_atomic(path, buffer.getvalue(), "OpenRaster file", durable=False)


def _group(
    groups: dict[tuple[str, ...], ElementTree.Element], names: tuple[str, ...]
) -> ElementTree.Element:
    for depth in range(1, len(names) + 1):
        key = names[:depth]
        if key not in groups:
            groups[key] = ElementTree.SubElement(groups[key[:-1]], "stack", {"name": key[-1]})
    return groups[names]


# -- Photoshop -------------------------------------------------------------------------------


def read_psd(path: str | os.PathLike[str]) -> tuple[tuple[int, int], list[Layer]]:
    """(canvas, layers bottom-up) of a Photoshop file, through ``psd-tools``; its header
    is checked against the limits before the file is parsed."""
    where = os.fspath(path)
    _check_size(path)
    with open(path, "rb") as handle:
        header = handle.read(26)
    if len(header) < 26 or header[:4] != b"8BPS":
        raise LayerError(f"{where}: not a Photoshop file (no 8BPS signature)")
    height, width = struct.unpack(">II", header[14:22])
    if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        raise LayerError(f"{where}: canvas {width}x{height}, each side must be 1..{MAX_SIDE}")
    from psd_tools import PSDImage  # the authoring extra

    try:
        document = PSDImage.open(path)
    except (ValueError, OSError, struct.error, KeyError, IndexError) as error:
        raise LayerError(f"{where}: can't read the Photoshop file ({error})") from None
    canvas = (int(document.width), int(document.height))
    layers: list[Layer] = []
    for layer in document.descendants():
        if len(layers) >= MAX_LAYERS:
            raise LayerError(f"{where}: more than {MAX_LAYERS} layers")
        if layer.is_group():
            continue
        groups: list[str] = []
        parent = layer.parent
        while parent is not None and parent is not document:
            groups.insert(0, str(getattr(parent, "name", "")))
            parent = parent.parent
        image = layer.topil()
        if image is None:  # an empty layer
            continue
        pixels = np.asarray(image.convert("RGBA"), dtype=np.uint8)
        left, top = int(layer.left), int(layer.top)
        placed = _placed(pixels, left, top, canvas)
        layers.append(Layer(tuple(groups), str(layer.name), placed, bool(layer.visible)))
    return canvas, layers
