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

from ._tomllines import TomlLines
from .artset import Layout
from .images import ImageError, read_png

_ENV_VAR = re.compile(r"\$\{(\w+)\}|\$(\w+)")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


class ImageChecks:
    """The image half of ``Loader``: each method reports problems through ``error``/``warn``."""

    root: Path
    lines: TomlLines
    digest: hashlib._Hash

    def error(self, message: str, drawing: str | None = None, line: int | None = None) -> None:
        raise NotImplementedError

    def warn(self, message: str, drawing: str | None = None, line: int | None = None) -> None:
        raise NotImplementedError

    def _file(
        self, label: str, ref: object, line: int | None, key: str = "image"
    ) -> tuple[Path, str] | None:
        if not isinstance(ref, str) or not ref:
            self.error(f"{key} must be a file name, got {ref!r}", label, line)
            return None
        unset = [a or b for a, b in _ENV_VAR.findall(ref) if (a or b) not in os.environ]
        if unset:
            self.error(
                f"{key} {ref!r} uses the environment variable {unset[0]}, which is not set",
                label,
                line,
            )
            return None
        path = self.root / os.path.expandvars(os.path.expanduser(ref))
        if not path.is_file():
            self.error(f"{key} {ref!r} not found ({path})", label, line)
            return None
        return path, ref

    def _read_image(
        self, label: str, ref: object, line: int | None, key: str = "image"
    ) -> tuple[npt.NDArray[np.uint8], str, bytes] | None:
        found = self._file(label, ref, line, key)
        if found is None:
            return None
        path, text = found
        try:
            data = path.read_bytes()
            image = read_png(path)
        except (OSError, ImageError) as error:
            self.error(f"{key} {text!r}: {error}", label, line)
            return None
        self.digest.update(text.encode() + b"\0" + data)
        return image, text, data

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
        loaded = self._read_image(label, entry.get("image"), line)
        if loaded is None:
            return None
        image, ref, _ = loaded
        if "crop" in entry:
            crop = entry["crop"]
            crop_line = self.lines.key(table, index, "crop")
            if not (
                isinstance(crop, list)
                and len(crop) == 4
                and all(_is_int(v) for v in crop)
                and crop[2] > 0
                and crop[3] > 0
            ):
                self.error(
                    "crop must be [x, y, width, height] integers with width, height > 0, "
                    f"got {crop!r}",
                    label,
                    crop_line,
                )
                return None
            image = _crop(image, *(int(v) for v in crop))
            ref = f"{ref} cropped to {crop}"
            line = crop_line
        height, width = image.shape[:2]
        if size and (width, height) != size:
            self.error(
                f"image {ref!r} is {width}x{height} pixels, {what} is {size[0]}x{size[1]}",
                label,
                line,
            )
            return None
        if "fill" in entry:
            fill = entry["fill"]
            if not (
                isinstance(fill, list)
                and len(fill) == 3
                and all(_is_int(v) and 0 <= v <= 255 for v in fill)
            ):
                self.error(
                    f"fill must be [r, g, b] integers 0..255, got {fill!r}",
                    label,
                    self.lines.key(table, index, "fill"),
                )
                return None
            image = _fill(image, fill)
        image.flags.writeable = False
        return image

    def _mask(
        self, index: int, label: str, entry: dict[str, Any], image: npt.NDArray[np.uint8]
    ) -> npt.NDArray[np.uint8] | None:
        line = self.lines.key("heads", index, "mask")
        loaded = self._read_image(label, entry["mask"], line, "mask")
        if loaded is None:
            return None
        mask, ref, data = loaded
        if mask.shape[:2] != image.shape[:2]:
            self.error(
                f"mask {ref!r} is {mask.shape[1]}x{mask.shape[0]} pixels, "
                f"the canvas is {image.shape[1]}x{image.shape[0]}",
                label,
                line,
            )
            return None
        has_alpha = len(data) > 25 and data[25] in (4, 6)  # PNG colour type: grey+alpha, RGBA
        factor = mask[..., 3] if has_alpha else mask[..., 0]
        out = image.copy()
        out[..., 3] = (image[..., 3].astype(np.uint16) * factor + 127) // 255
        return out

    def _check_feathering(
        self, image: npt.NDArray[np.uint8], layout: Layout, label: str, line: int | None
    ) -> None:
        for key, region in (("eyes", layout.eyes), ("mouth", layout.mouth)):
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
