"""PNG in and out for the receiver, without OpenCV (receiver/ does not import cv2).

This file knows how to turn a PNG file into an RGBA array and back; it knows nothing
about art sets. Reading goes through PyAV's PNG decoder (every PNG colour type and
bit depth, interlaced or not), bounded: the file's size and its header's pixel count
are checked against limits before anything is decoded (a 31 KB PNG can say 16000 x
16000 pixels, a gigabyte decoded); writing is a tiny deterministic encoder (zlib, filter 2).
"""

from __future__ import annotations

import io
import os
import stat
import struct
import zlib
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError, read_input, write_atomic

__all__ = [
    "MAX_PNG_BYTES",
    "MAX_PNG_PIXELS",
    "ImageError",
    "PngHeader",
    "decode_png",
    "png_header",
    "png_size",
    "read_png",
    "write_png",
]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_HEADER_BYTES: Final = 33  # signature, IHDR length and type, 13 bytes of fields, CRC

MAX_PNG_BYTES: Final = 64 * 2**20
"""Bytes of one PNG file at most (a larger file is refused from its size, unread)."""
MAX_PNG_PIXELS: Final = 4096 * 4096
"""Pixels of one PNG at most (refused from the header, before decoding: 64 MiB as RGBA8)."""

# PNG colour type -> (channels, allowed bit depths), PNG spec 11.2.2
_COLOUR_TYPES: Final = {
    0: (1, (1, 2, 4, 8, 16)),  # grey
    2: (3, (8, 16)),  # RGB
    3: (1, (1, 2, 4, 8)),  # palette
    4: (2, (8, 16)),  # grey + alpha
    6: (4, (8, 16)),  # RGBA
}


class ImageError(InkfaceError, ValueError):
    """The file is not a PNG this reader can decode (message names the file). An
    InkfaceError, so the commands print it as one line; a ValueError as it always was."""


@dataclass(frozen=True)
class PngHeader:
    """The IHDR of a PNG: what decoding it would cost, known before decoding."""

    width: int
    height: int
    bit_depth: int
    colour_type: int  # 0 grey, 2 RGB, 3 palette, 4 grey + alpha, 6 RGBA
    interlace: int

    @property
    def pixels(self) -> int:
        return self.width * self.height

    @property
    def has_alpha(self) -> bool:
        """An alpha channel of its own (grey + alpha, RGBA); tRNS transparency aside."""
        return self.colour_type in (4, 6)

    @property
    def decoded_bytes(self) -> int:
        """Bytes of the image at its own depth (the decoder's frame before RGBA8)."""
        channels = _COLOUR_TYPES[self.colour_type][0]
        return self.height * ((self.width * channels * self.bit_depth + 7) // 8)


def png_header(data: bytes, path: str | os.PathLike[str]) -> PngHeader:
    """The IHDR fields from the first 33 bytes of ``data``; ImageError naming ``path``
    when they are not a PNG's (signature, IHDR first, sizes 1..2^31-1, a valid colour
    type and bit depth)."""
    head = data[:_HEADER_BYTES]
    if len(head) < _HEADER_BYTES or head[:8] != _SIGNATURE or head[8:16] != b"\x00\x00\x00\x0dIHDR":
        raise ImageError(f"{os.fspath(path)}: not a PNG file")
    width, height, depth, colour, compression, filtering, interlace = struct.unpack(
        ">IIBBBBB", head[16:29]
    )
    where = os.fspath(path)
    if not (0 < width < 2**31 and 0 < height < 2**31):
        raise ImageError(f"{where}: PNG header says {width}x{height} pixels")
    if colour not in _COLOUR_TYPES or depth not in _COLOUR_TYPES[colour][1]:
        raise ImageError(
            f"{where}: PNG header has colour type {colour} with bit depth {depth}, "
            "which no PNG can have"
        )
    if compression or filtering or interlace > 1:
        raise ImageError(f"{where}: PNG header has unknown compression, filter or interlace")
    return PngHeader(width, height, depth, colour, interlace)


def png_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk without decoding it; ImageError if not a PNG.

    Reads the first 33 bytes only; a device, FIFO or folder is an OSError (never waited on).
    """
    header = png_header(_read_head(path), path)
    return header.width, header.height


def _read_head(path: str | os.PathLike[str]) -> bytes:
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ImageError(f"{os.fspath(path)}: not a regular file")
        return os.read(fd, _HEADER_BYTES)
    finally:
        os.close(fd)


def read_png(
    path: str | os.PathLike[str],
    *,
    max_pixels: int = MAX_PNG_PIXELS,
    max_bytes: int = MAX_PNG_BYTES,
) -> npt.NDArray[np.uint8]:
    """Decode a PNG to (H, W, 4) uint8 RGBA, straight (not premultiplied) alpha.

    Grey, palette and RGB images get alpha 255 (or their tRNS transparency); 16-bit
    channels are reduced to 8 bits. Bounded: the file is read only if it is a regular
    file of at most ``max_bytes`` (else protocol.InputRefused, an OSError, naming the file
    and the limit), and decoded only if its header says at most ``max_pixels`` (else
    ImageError naming the file and the limit). OSError if the file can't be opened,
    ImageError if it isn't a decodable PNG.
    """
    return decode_png(read_input(path, "PNG image", limit=max_bytes), path, max_pixels=max_pixels)


def decode_png(
    data: bytes, path: str | os.PathLike[str], *, max_pixels: int = MAX_PNG_PIXELS
) -> npt.NDArray[np.uint8]:
    """Decode PNG bytes (read from ``path``, named in errors) to (H, W, 4) uint8 RGBA.

    The header is checked first (``png_header``; at most ``max_pixels``), so nothing is
    decoded that its header does not allow. ImageError if it can't be decoded.
    """
    header = png_header(data, path)
    where = os.fspath(path)
    if header.pixels > max_pixels:
        raise ImageError(
            f"{where}: {header.width}x{header.height} = {header.pixels} pixels, "
            f"the limit for a PNG is {max_pixels}"
        )
    import av  # deferred: importing PyAV costs ~0.1 s

    try:
        with av.open(io.BytesIO(data), mode="r", format="png_pipe") as container:
            frame = next(container.decode(video=0))
            rgba = frame.to_ndarray(format="rgba")
    except (av.error.FFmpegError, StopIteration, ValueError) as error:
        raise ImageError(f"{where}: can't decode PNG ({error})") from None
    if rgba.shape[:2] != (header.height, header.width):
        raise ImageError(
            f"{where}: decoded {rgba.shape[1]}x{rgba.shape[0]} pixels, "
            f"its header says {header.width}x{header.height}"
        )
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
