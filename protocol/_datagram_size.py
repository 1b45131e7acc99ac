"""Datagram sizes without encoding: what a parameter datagram will take on a line.

This file knows the bit cost of each part of _datagram.py's layout (header, stream block,
key frame, Rice-coded delta frame, refresh slot, tag) as arithmetic, for a sender that
must choose before it encodes (rate control on a slow line); it knows nothing about
lines, baud or time. docs/protocol.md sections 3.1-3.3 and 3.7.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._datagram import (
    AUTH_TAG_BYTES,
    HEADER_BYTES,
    RICE_BASE,
    RICE_ESCAPE,
    RICE_MAX_SHIFT,
    STREAM_BLOCK_BYTES,
    refresh_index,
)
from ._params import PARAM_COUNT

__all__ = ["delta_datagram_bits", "key_datagram_bytes"]

IntArray = npt.NDArray[np.int_]

_KEY_FRAME_BITS = 1 + 8 * PARAM_COUNT  # tracked, ten absolute codes
_DELTA_FRAME_BITS = 4  # tracked, changed, 2-bit shift
_REPEAT_BITS = 2
_SLOT_BITS = 8
_ESCAPED_BITS = RICE_ESCAPE + 8
_SHIFTS = np.arange(RICE_MAX_SHIFT + 1)[:, None] + np.array(RICE_BASE)[None, :]  # (4, 10)


def key_datagram_bytes(authenticated: bool = False) -> int:
    """Bytes of a key datagram of one frame: header, stream block, the key frame and, when
    ``authenticated``, the tag: 21 (25 signed), docs/protocol.md 3.7."""
    body = (_KEY_FRAME_BITS + 7) // 8
    return HEADER_BYTES + STREAM_BLOCK_BYTES + body + (AUTH_TAG_BYTES if authenticated else 0)


def delta_datagram_bits(previous: npt.ArrayLike, codes: npt.ArrayLike, seq: int) -> IntArray:
    """Bits of the one-frame delta datagrams ``seq`` taking ``previous`` (10,) codes to
    each row of ``codes`` (M, 10), without an auth tag, for all rows at once: (M,).

    Row i costs what ``encode_datagram(Datagram(seq, frame_records(previous, [(row,
    True)], False, seq)))`` makes, 8 x its length: the smallest Rice shift's deltas, the
    refresh slot of ``seq`` (section 3.3) as 8 bits, or 2 bits for an unchanged frame of a
    datagram without a slot (a repeat frame).
    """
    before = np.asarray(previous, dtype=np.int_)
    slot = refresh_index(seq)
    deltas = ((np.asarray(codes, dtype=np.int_) - before[None, :] + 128) & 0xFF) - 128
    if slot is not None:
        deltas[:, slot] = 0
    zigzag = np.where(deltas >= 0, 2 * deltas, -2 * deltas - 1)
    quotient = zigzag[:, None, :] >> _SHIFTS[None, :, :]  # (M, 4 shifts, 10)
    rice = np.where(quotient < RICE_ESCAPE, quotient + 1 + _SHIFTS[None], _ESCAPED_BITS)
    if slot is not None:
        rice[:, :, slot] = 0
    body = _DELTA_FRAME_BITS + rice.sum(axis=2).min(axis=1)
    if slot is None:  # an unchanged frame without a refresh slot is a repeat frame
        body = np.where((deltas == 0).all(axis=1), _REPEAT_BITS, body)
    else:
        body = body + _SLOT_BITS
    return np.asarray(8 * (HEADER_BYTES + (body + 7) // 8))
