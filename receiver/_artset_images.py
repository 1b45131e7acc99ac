"""Art-set images: finding, reading, cropping, filling and masking the drawings' files.

This file knows the optional image keys (``crop``, ``fill``, ``mask``, ``${VAR}`` paths)
and the feathering check; it knows nothing about manifests' other tables (that is
``_artset_check.Loader``, which mixes this in). Private: use receiver.artset.
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface.protocol import read_input
from inkface.receiver._artset_text import shown, shown_path
from inkface.receiver._tomllines import TomlLines
from inkface.receiver.artset import MAX_TOTAL_PIXELS, Layout
from inkface.receiver.images import (
    MAX_PNG_BYTES,
    MAX_PNG_PIXELS,
    ImageError,
    PngHeader,
    decode_png,
    png_header,
)

_Rectangle = tuple[int, int, int, int]  # x, y, width, height
_ENV_VAR = re.compile(r"\$\{(\w+)\}|\$(\w+)")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


class ImageChecks:
    """The image half of ``Loader``: each method reports problems through ``error``/``warn``.

    ``pixels_left`` is the rest of the set's pixel budget (``MAX_TOTAL_PIXELS``): every
    image's header is charged against it before the image is decoded.
    """

    root: Path
    lines: TomlLines
    digest: hashlib._Hash
    pixels_left: int

    def error(self, message: str, drawing: str | None = None, line: int | None = None) -> None:
        raise NotImplementedError

    def warn(self, message: str, drawing: str | None = None, line: int | None = None) -> None:
        raise NotImplementedError

    def _file(
        self, label: str, ref: object, line: int | None, key: str = "image"
    ) -> tuple[Path, str] | None:
        if not isinstance(ref, str) or not ref:
            self.error(f"{key} must be a file name, got {shown(ref)}", label, line)
            return None
        unset = [a or b for a, b in _ENV_VAR.findall(ref) if (a or b) not in os.environ]
        if unset:
            self.error(
                f"{key} {shown(ref)} uses the environment variable {shown(unset[0])[1:-1]}, "
                "which is not set",
                label,
                line,
            )
            return None
        path = self.root / os.path.expandvars(os.path.expanduser(ref))
        try:
            found = "\0" not in os.fspath(path) and path.exists()
        except OSError:  # a name too long, say: not a file it can be
            found = False
        if not found:
            self.error(f"{key} {shown(ref)} not found ({shown_path(os.fspath(path))})", label, line)
            return None
        return path, ref

    def _read_image(
        self,
        label: str,
        ref: object,
        line: int | None,
        key: str = "image",
        size: tuple[int, int] | None = None,
        what: str = "",
    ) -> tuple[npt.NDArray[np.uint8], str, PngHeader] | None:
        """Read, check and decode one PNG: the file's size, then its header (against
        ``size`` when given, the PNG pixel limit and the set's budget), then the pixels."""
        found = self._file(label, ref, line, key)
        if found is None:
            return None
        path, text = found
        try:
            data = read_input(path, "PNG image", limit=MAX_PNG_BYTES)
            header = png_header(data, path)
        except (OSError, ImageError) as error:
            self.error(f"{key} {shown(text)}: {error}", label, line)
            return None
        width, height = header.width, header.height
        if size and (width, height) != size:
            self.error(
                f"{key} {shown(text)} is {width}x{height} pixels, {what} is {size[0]}x{size[1]}",
                label,
                line,
            )
            return None
        if header.pixels > MAX_PNG_PIXELS:
            self.error(
                f"{key} {shown(text)} is {width}x{height} = {header.pixels} pixels, "
                f"the limit for a PNG is {MAX_PNG_PIXELS}",
                label,
                line,
            )
            return None
        if header.pixels > self.pixels_left:
            self.error(
                f"{key} {shown(text)} ({width}x{height}) is over the set's pixel budget: "
                f"all its images together have at most {MAX_TOTAL_PIXELS} pixels",
                label,
                line,
            )
            return None
        self.pixels_left -= header.pixels
        try:
            image = decode_png(data, path)
        except ImageError as error:
            self.error(f"{key} {shown(text)}: {error}", label, line)
            return None
        self.digest.update(text.encode() + b"\0" + data)
        return image, text, header

    def _image(
        self,
        table: str,
        index: int,
        label: str,
        entry: dict[str, Any],
        size: tuple[int, int] | None,
        what: str,
    ) -> npt.NDArray[np.uint8] | None:
        line = self.lines.key(table, index, "image")
        ok, crop = self._crop_rectangle(table, index, label, entry, size, what)
        if not ok:
            return None
        # without a crop the file must be the expected size, checked from its header
        loaded = self._read_image(
            label, entry.get("image"), line, size=None if crop else size, what=what
        )
        if loaded is None:
            return None
        image = loaded[0] if crop is None else _crop(loaded[0], *crop)
        if "fill" in entry:
            fill = entry["fill"]
            if not (
                isinstance(fill, list)
                and len(fill) == 3
                and all(_is_int(v) and 0 <= v <= 255 for v in fill)
            ):
                self.error(
                    f"fill must be [r, g, b] integers 0..255, got {shown(fill)}",
                    label,
                    self.lines.key(table, index, "fill"),
                )
                return None
            image = _fill(image, fill)
        image.flags.writeable = False
        return image

    def _crop_rectangle(
        self,
        table: str,
        index: int,
        label: str,
        entry: dict[str, Any],
        size: tuple[int, int] | None,
        what: str,
    ) -> tuple[bool, _Rectangle | None]:
        """(ok, the drawing's ``crop`` or None without one), checked before any image is
        read: its size must be the region's (or at most a PNG's)."""
        if "crop" not in entry:
            return True, None
        crop = entry["crop"]
        line = self.lines.key(table, index, "crop")
        if not (
            isinstance(crop, list)
            and len(crop) == 4
            and all(_is_int(v) and abs(v) < 2**31 for v in crop)
            and crop[2] > 0
            and crop[3] > 0
        ):
            self.error(
                "crop must be [x, y, width, height] integers with width, height > 0, "
                f"got {shown(crop)}",
                label,
                line,
            )
            return False, None
        x, y, width, height = (int(v) for v in crop)
        if size and (width, height) != size:
            ref = f"{entry.get('image')} cropped to {crop}"
            self.error(
                f"image {shown(ref)} is {width}x{height} pixels, {what} is {size[0]}x{size[1]}",
                label,
                line,
            )
            return False, None
        if width * height > MAX_PNG_PIXELS:
            self.error(
                f"crop {shown(crop)} is {width * height} pixels, at most {MAX_PNG_PIXELS}",
                label,
                line,
            )
            return False, None
        return True, (x, y, width, height)

    def _mask(
        self,
        index: int,
        label: str,
        entry: dict[str, Any],
        image: npt.NDArray[np.uint8],
    ) -> npt.NDArray[np.uint8] | None:
        line = self.lines.key("heads", index, "mask")
        size = (image.shape[1], image.shape[0])
        loaded = self._read_image(label, entry["mask"], line, "mask", size, "the canvas")
        if loaded is None:
            return None
        mask, _, header = loaded
        factor = mask[..., 3] if header.has_alpha else mask[..., 0]
        out = image.copy()
        out[..., 3] = (image[..., 3].astype(np.uint16) * factor + 127) // 255
        return out

    def _check_feathering(
        self, image: npt.NDArray[np.uint8], layout: Layout, label: str, line: int | None
    ) -> None:
        for key, region in layout.drawn_regions:
            x0, y0 = region.x + region.width // 4, region.y + region.height // 4
            core = image[
                y0 : y0 + max(region.height // 2, 1), x0 : x0 + max(region.width // 2, 1), 3
            ]
            if core.size and float(core.mean()) > 128:
                self.warn(
                    f"alpha over the middle of the {key} region averages {core.mean():.0f}/255; "
                    "feather it to ~0 there or the part won't show",
                    label,
                    line,
                )


def _crop(
    image: npt.NDArray[np.uint8], x: int, y: int, width: int, height: int
) -> npt.NDArray[np.uint8]:
    """The rectangle [x, x+width) x [y, y+height) of image; transparent past its edges."""
    out = np.zeros((height, width, 4), dtype=np.uint8)
    h, w = image.shape[:2]
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + width, w), min(y + height, h)
    if x1 > x0 and y1 > y0:
        out[y0 - y : y1 - y, x0 - x : x1 - x] = image[y0:y1, x0:x1]
    return out


def _fill(image: npt.NDArray[np.uint8], colour: list[int]) -> npt.NDArray[np.uint8]:
    """image "over" an opaque colour, in uint8 (straight alpha in, alpha 255 out)."""
    alpha = image[..., 3:4].astype(np.uint32)
    rgb = (
        image[..., :3].astype(np.uint32) * alpha
        + np.array(colour, dtype=np.uint32) * (255 - alpha)
        + 127
    ) // 255
    out = np.empty_like(image)
    out[..., :3] = rgb.astype(np.uint8)
    out[..., 3] = 255
    return out
