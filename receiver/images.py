"""PNG in and out for the receiver, without OpenCV (receiver/ does not import cv2).

This file knows how to turn a PNG file into an RGBA array and back; it knows nothing
about art sets. Reading goes through PyAV's PNG decoder (every PNG colour type and
bit depth, interlaced or not); writing is a tiny deterministic encoder (zlib, filter 0).
"""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np
import numpy.typing as npt

from protocol import write_atomic

__all__ = ["ImageError", "read_png", "write_png", "png_size"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class ImageError(ValueError):
    """The file is not a PNG this reader can decode (message names the file)."""


def png_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk without decoding it; ImageError if not a PNG."""
    with open(path, "rb") as handle:
        head = handle.read(24)
    if len(head) < 24 or head[:8] != _SIGNATURE or head[12:16] != b"IHDR":
        raise ImageError(f"{path}: not a PNG file")
    width, height = struct.unpack(">II", head[16:24])
    return int(width), int(height)


def read_png(path: str | os.PathLike[str]) -> npt.NDArray[np.uint8]:
    """Decode a PNG to (H, W, 4) uint8 RGBA, straight (not premultiplied) alpha.

    Grey, palette and RGB images get alpha 255 (or their tRNS transparency); 16-bit
    channels are reduced to 8 bits. OSError if the file can't be opened, ImageError if
    it isn't a decodable PNG.
    """
    png_size(path)  # cheap signature check first: a clear error for a non-PNG
    import av  # deferred: importing PyAV costs ~0.1 s

    try:
        with av.open(os.fspath(path), format="png_pipe") as container:
            frame = next(container.decode(video=0))
            rgba = frame.to_ndarray(format="rgba")
    except (av.error.FFmpegError, StopIteration, ValueError) as error:
        raise ImageError(f"{path}: can't decode PNG ({error})") from None
    return np.ascontiguousarray(rgba, dtype=np.uint8)


def encode_png(rgba: npt.ArrayLike, compress_level: int = 6) -> bytes:
    """(H, W, 4) RGBA or (H, W, 3) RGB uint8 -> PNG bytes (8 bits per channel).

    Every row uses filter 2 ("Up": the difference with the row above, mod 256), then
    zlib at ``compress_level``. Deterministic: the same array always gives the same bytes.
    The project's one PNG encoder (sinks, contact sheets, generated art sets).
    """
    image = np.ascontiguousarray(rgba, dtype=np.uint8)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"image has shape {image.shape}, expected (H, W, 3) or (H, W, 4)")
    height, width, channels = image.shape
    rows = image.reshape(height, width * channels)
    filtered = np.empty((height, width * channels + 1), dtype=np.uint8)
    filtered[:, 0] = 2
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:], dtype=np.uint8, casting="unsafe")
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 6 if channels == 4 else 2, 0, 0, 0)
    return b"".join(
        [
            _SIGNATURE,
            _chunk(b"IHDR", ihdr),
            _chunk(b"IDAT", zlib.compress(filtered.tobytes(), compress_level)),
            _chunk(b"IEND", b""),
        ]
    )


def write_png(
    path: str | os.PathLike[str],
    rgba: npt.ArrayLike,
    what: str = "PNG image",
    compress_level: int = 6,
) -> None:
    """Write (H, W, 4|3) uint8 RGB(A) to ``path`` as PNG, atomically (temp file + rename).

    protocol.FileError naming ``what`` and the path when it can't be written.
    """
    write_atomic(path, encode_png(rgba, compress_level), what, durable=False)


def _chunk(kind: bytes, payload: bytes) -> bytes:
    crc = zlib.crc32(kind + payload) & 0xFFFFFFFF
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", crc)
