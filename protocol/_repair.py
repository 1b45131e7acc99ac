"""What the receiver keeps of a gap it gave up: enough to repair the codes when a missing
datagram comes after all (docs/protocol.md 4.2, "Repair").

This file knows how to replay decoded datagrams over a filled hole; when a gap is given up
and what a datagram does to the decoding position is ``_receiver.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ._datagram import ALL_FRESH, StreamInfo

__all__ = ["Repair", "Resolved", "Unit"]

Codes = tuple[int, ...]

_REPAIR_WINDOW = 64  # datagrams decoded after a gap while a late one may still repair it

Resolved = list[tuple[Codes, bool, int]]
"""(codes, tracked, fresh mask) per frame: see ``protocol.apply_frames``."""


@dataclass(slots=True)
class Unit:
    """A parsed datagram waiting to be applied."""

    seq: int
    count: int
    stream: StreamInfo | None
    resolve: Callable[[Codes | None], Resolved]
    arrived: float = 0.0
    due: float = -math.inf
    """Its earliest plausible arrival: before then, it waits and gives way to another
    datagram with its sequence number (``protocol._horizon.Timeline``)."""


class Repair:
    """What a late datagram of a given-up gap needs to repair the codes: the state before
    the oldest open gap, the gaps' sequence numbers, and every datagram decoded since."""

    def __init__(self) -> None:
        self.holes: set[int] = set()
        self._base: tuple[int, Codes, int] | None = None  # (ext, codes, fresh) before it
        self._history: dict[int, Unit] = {}

    def clear(self) -> None:
        self.holes.clear()
        self._base = None
        self._history.clear()

    def open(self, first_missing: int, first_waiting: int, codes: Codes, fresh: int) -> None:
        if self._base is None:
            self._base = (first_missing, codes, fresh)
        self.holes.update(range(first_missing, first_waiting))

    def note(self, ext: int, unit: Unit, fresh: int) -> None:
        """A datagram was decoded; nothing left to repair once every code is exact."""
        if self._base is None:
            return
        self._history[ext] = unit
        if fresh == ALL_FRESH or len(self._history) > _REPAIR_WINDOW:
            self.clear()

    def fill(self, ext: int, unit: Unit, next_ext: int) -> tuple[Codes, int] | None:
        """The codes and exact-mask for the next frame with ``unit`` in its place."""
        self.holes.discard(ext)
        self._history[ext] = unit
        if self._base is None:
            return None
        start, codes, fresh = self._base
        for position in range(start, next_ext):
            done = self._history.get(position)
            if done is None:  # still missing
                fresh = 0
                continue
            frames = done.resolve(codes)
            for _, _, bits in frames:
                fresh |= bits
            codes = frames[-1][0]
        if not self.holes:
            self.clear()
        return codes, fresh
