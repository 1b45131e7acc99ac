"""Who drives the face when nothing but the datagrams says so: the source lock
(docs/protocol.md 4.5).

This file knows the histories of sources (any hashable: a receiver passes (host, port))
and the rules that move the lock between them; it knows nothing about sockets or
datagram bytes (the caller says when a source's datagram decoded) and reads no clock:
``now`` (seconds) is passed in.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass

__all__ = ["LockConfig", "SourceLock"]


@dataclass(frozen=True, slots=True)
class LockConfig:
    """How hard it is to take the face from the sender that has it."""

    relock_s: float = 3.0
    """The silence after which an established sender (one that held the lock this long)
    may lose it to another with a valid history. Default 3 s."""
    grace_s: float = 0.5
    """The shortest silence after which any locked sender may lose it: a source that
    locked with one datagram or a short burst holds it this long after its last."""
    confirm_s: float = 0.5
    """How long a newcomer's valid history must be before it may take over."""
    confirm_datagrams: int = 4
    """And how many valid datagrams it must hold."""
    max_gap_s: float = 1.0
    """A history ends after this long without a valid datagram; the next one starts anew."""
    max_rate_margin: float = 2.0
    """A history in which more frames decoded than ``margin x fps x its length`` plus a
    second's worth is a flood (replays sent as fast as they go), not a sender: it starts
    anew, so it never gets long enough to take over; and a locked source that floods is
    not heard from then on (a flood that locked first falls silent for the lock)."""
    max_sources: int = 8
    """Histories kept besides the locked source's (the least recently heard goes)."""


@dataclass(slots=True)
class _History:
    start: float
    last: float
    datagrams: int = 0
    frames: int = 0
    flooded: bool = False  # it sent faster than any sender, once


class SourceLock:
    """The lock and the valid histories that may claim it.

    ``screen(source, now)`` says, before any parsing, whether a datagram from ``source``
    is worth decoding (the locked source, or a candidate while the locked one has been
    silent long enough that a candidate could soon take over); else it is foreign.
    ``valid(source, frames, fps, now)`` reports that a datagram of ``source`` decoded
    (``frames`` new frames of a stream at ``fps``); it returns True when ``source`` holds
    the lock afterwards. The rules (docs/protocol.md 4.5):

    - with no lock, the first source whose datagram decodes locks;
    - another source takes over only when the locked one has been silent for
      ``min(relock_s, max(grace_s, how long it has held the lock))`` and the newcomer has
      a valid history of at least ``confirm_s`` and ``confirm_datagrams``: one datagram
      of a stranger never takes the face, and a stranger that locked first with a
      burst loses it to a sender that keeps going.
    """

    def __init__(self, config: LockConfig | None = None) -> None:
        self.config = config if config is not None else LockConfig()
        self.locked: Hashable | None = None
        self.changes = 0
        """Takeovers: how often the lock moved from one source to another."""
        self._locked_at = 0.0
        self._last = 0.0  # the locked source's last valid datagram
        self._own = _History(0.0, 0.0)  # the locked source's history
        self._others: dict[Hashable, _History] = {}

    def silence(self, now: float) -> float:
        """Seconds since the locked source's last valid datagram (0 without a lock)."""
        return max(0.0, now - self._last) if self.locked is not None else 0.0

    def required_silence(self) -> float:
        """How long the locked source must be silent before another may take over."""
        c = self.config
        return min(c.relock_s, max(c.grace_s, self._last - self._locked_at))

    def screen(self, source: Hashable, now: float) -> bool:
        """Whether a datagram of ``source`` is worth decoding (else it is foreign)."""
        return source == self.locked or self.open(now)

    def open(self, now: float) -> bool:
        """Whether a newcomer's datagrams are worth decoding now: there is no lock, or the
        locked source has been silent so long that one could soon take over."""
        if self.locked is None:
            return True
        watch = self.required_silence() - self.config.confirm_s - self.config.max_gap_s / 4
        return self.silence(now) >= max(0.0, watch)

    def flooding(self) -> bool:
        """Whether the locked source floods: its valid frames came faster than any sender
        sends (``max_rate_margin``), or the caller said its datagrams did (``flooded``).
        It is not heard from then on: it keeps the lock only until another source has a
        valid history and the silence rule lets that one take over."""
        return self.locked is not None and self._own.flooded

    def flooded(self, source: Hashable) -> None:
        """``source`` sent datagrams at a flood's rate (whether or not they decoded)."""
        if source == self.locked:
            self._own.flooded = True
        else:
            self._others.pop(source, None)  # its history starts anew

    def valid(self, source: Hashable, frames: int, fps: float, now: float) -> bool:
        if self.locked is None:
            self._lock(source, now, _History(now, now))
        if source == self.locked:
            self._own = self._noted(self._own, frames, fps, now)
            if not self.flooding():
                self._last = now
            return True
        history = self._note(source, frames, fps, now)
        if self._confirmed(history) and self.silence(now) >= self.required_silence():
            self.changes += 1
            self._lock(source, now, history)
            return True
        return False

    def forget(self, source: Hashable) -> None:
        """Drop what is known of ``source`` (it never decoded, or it was evicted)."""
        self._others.pop(source, None)

    def _lock(self, source: Hashable, now: float, history: _History) -> None:
        self._others.pop(source, None)
        self.locked, self._locked_at, self._last = source, history.start, now
        self._own = history

    def _note(self, source: Hashable, frames: int, fps: float, now: float) -> _History:
        history = self._noted(self._others.pop(source, None), frames, fps, now)
        self._others[source] = history  # most recently heard last
        while len(self._others) > self.config.max_sources:
            del self._others[next(iter(self._others))]
        return history

    def _noted(self, history: _History | None, frames: int, fps: float, now: float) -> _History:
        """``history`` with one more valid datagram of ``frames`` frames at ``now``."""
        c = self.config
        if history is None or now - history.last > c.max_gap_s:
            history = _History(now, now, flooded=history is not None and history.flooded)
        history.datagrams += 1
        history.frames += frames
        history.last = now
        if history.frames > c.max_rate_margin * fps * (now - history.start) + fps:
            history = _History(now, now, 1, frames, flooded=True)  # a flood: it starts anew
        return history

    def _confirmed(self, history: _History) -> bool:
        c = self.config
        return (
            history.last - history.start >= c.confirm_s and history.datagrams >= c.confirm_datagrams
        )
