"""Names under the faces of a room's grid: a tiny 5x7 bitmap font, rasterised with numpy.

This file knows the glyphs of the characters a participant name may hold (letters,
shown as capitals, digits, ``_`` and ``-``) and how to turn a name into a coverage
mask; it knows nothing about GL, rooms or networks (no cv2, no font files).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["GLYPH_H", "GLYPH_W", "label_mask"]

GLYPH_W, GLYPH_H = 5, 7
# Each glyph: 7 rows of 5 bits (bit 4 = leftmost column), as 7 two-digit hex numbers.
_GLYPHS = {
    "A": "0E11111F111111",
    "B": "1E11111E11111E",
    "C": "0E11101010110E",
    "D": "1C12111111121C",
    "E": "1F10101E10101F",
    "F": "1F10101E101010",
    "G": "0E1110171111 0F",
    "H": "1111111F111111",
    "I": "0E04040404040E",
    "J": "070202020212 0C",
    "K": "11121418141211",
    "L": "1010101010101F",
    "M": "111B1515111111",
    "N": "11111915131111",
    "O": "0E11111111110E",
    "P": "1E11111E101010",
    "Q": "0E11111115120D",
    "R": "1E11111E141211",
    "S": "0F10100E01011E",
    "T": "1F040404040404",
    "U": "1111111111110E",
    "V": "11111111110A04",
    "W": "11111115151B11",
    "X": "11110A040A1111",
    "Y": "11110A04040404",
    "Z": "1F01020408101F",
    "0": "0E11131519110E",
    "1": "040C040404040E",
    "2": "0E11010204081F",
    "3": "1F02040201110E",
    "4": "02060A121F0202",
    "5": "1F101E0101110E",
    "6": "0608101E11110E",
    "7": "1F010204080808",
    "8": "0E11110E11110E",
    "9": "0E11110F01020C",
    "-": "0000001F000000",
    "_": "0000000000001F",
    " ": "00000000000000",
}
_UNKNOWN = "1F11111111111F"


def _bitmap(code: str) -> npt.NDArray[np.bool_]:
    digits = code.replace(" ", "")
    rows = [int(digits[i : i + 2], 16) for i in range(0, 14, 2)]
    return np.array([[(row >> (4 - c)) & 1 for c in range(GLYPH_W)] for row in rows], dtype=bool)


_BITMAPS = {char: _bitmap(code) for char, code in _GLYPHS.items()}


def label_mask(text: str, scale: int = 2, max_width: int | None = None) -> npt.NDArray[np.uint8]:
    """(7 * scale + 2 * scale, width) uint8 coverage (255 = ink) of ``text`` in capitals,
    one blank column between glyphs; cut to ``max_width`` pixels (with an ellipsis-free
    hard cut: the name's start is what identifies it)."""
    scale = max(1, int(scale))
    glyphs = [_BITMAPS.get(char.upper(), _bitmap(_UNKNOWN)) for char in text] or [_BITMAPS[" "]]
    gap = np.zeros((GLYPH_H, 1), dtype=bool)
    row = np.concatenate([part for glyph in glyphs for part in (glyph, gap)][:-1], axis=1)
    big = np.kron(row, np.ones((scale, scale), dtype=bool))
    padded = np.pad(big, ((scale, scale), (0, 0)))
    mask = np.where(padded, 255, 0).astype(np.uint8)
    return mask[:, :max_width] if max_width is not None else mask
