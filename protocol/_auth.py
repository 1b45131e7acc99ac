"""Datagram authentication: a truncated HMAC tag with replay protection (pre-shared key).

This file knows the tag's inputs and the replay rule (docs/protocol.md,
"Authentication"); it never reads a clock itself: the sender's and the receiver's clock
(seconds, Unix time; hosts kept within about 2 s of each other, e.g. by NTP) are
callables given to it.

tag = HMAC-SHA256(key, b"inkface-auth-v1" || window (8 bytes, big-endian) || datagram
without its tag)[:4], where window = floor(send time / 2 s). The receiver tries the
windows of its own now (now-2 .. now+1 windows, most likely first) and refuses a
tag it has already accepted within those windows: a copy of a datagram is refused
whenever it comes, and an old datagram's window no longer verifies.
"""

from __future__ import annotations

import hashlib
import hmac
import math
from collections.abc import Callable

__all__ = ["AUTH_WINDOW_S", "KEY_FILE_LIMIT", "Signer", "ReplayGuard", "auth_tag", "load_key"]

AUTH_WINDOW_S = 2.0
KEY_FILE_LIMIT = 64 * 2**10
"""Largest key file read (bytes): a key is 16 bytes or more, typically 32 hex digits."""
_CONTEXT = b"inkface-auth-v1"
_TAG_BYTES = 4
_WINDOWS = (0, -1, 1, -2)  # offsets tried, most likely first
Clock = Callable[[], float]


def auth_tag(key: bytes, window: int, signed: bytes) -> bytes:
    """The 4-byte tag of ``signed`` (a datagram up to its tag) in ``window``."""
    mac = hmac.new(key, _CONTEXT + window.to_bytes(8, "big", signed=True) + signed, hashlib.sha256)
    return mac.digest()[:_TAG_BYTES]


def load_key(data: bytes) -> bytes:
    """A key file's content -> key bytes: surrounding whitespace removed; at least 16 bytes."""
    key = data.strip()
    if len(key) < 16:
        from ._errors import ProtocolError

        raise ProtocolError(
            f"key is {len(key)} bytes, it must be at least 16 (e.g. 32 random hex digits)"
        )
    return key


class Signer:
    """``SenderSession``'s authenticator: signed bytes -> tag, in the window of ``clock()``."""

    def __init__(self, key: bytes, clock: Clock | None = None) -> None:
        self._key = key
        self._clock = clock
        self.now: float = 0.0
        """Send time used when no clock was given (set it before each datagram)."""

    def __call__(self, signed: bytes) -> bytes:
        now = self._clock() if self._clock is not None else self.now
        return auth_tag(self._key, math.floor(now / AUTH_WINDOW_S), signed)


class ReplayGuard:
    """``ReceiverSession``'s verifier: (signed, tag) -> accepted, refusing copies.

    Work per datagram: at most four HMACs over a short input, and a set lookup; the
    set of accepted tags holds four windows' worth and is pruned as time moves on.
    """

    def __init__(self, key: bytes, clock: Clock | None = None) -> None:
        self._key = key
        self._clock = clock
        self.now: float = 0.0
        self._seen: dict[int, set[bytes]] = {}
        self.replays = 0
        self.failures = 0

    def __call__(self, signed: bytes, tag: bytes) -> bool:
        now = self._clock() if self._clock is not None else self.now
        current = math.floor(now / AUTH_WINDOW_S)
        for old in [w for w in self._seen if w < current + min(_WINDOWS)]:
            del self._seen[old]
        for offset in _WINDOWS:
            window = current + offset
            if hmac.compare_digest(auth_tag(self._key, window, signed), tag):
                seen = self._seen.setdefault(window, set())
                if tag in seen:
                    self.replays += 1
                    return False
                seen.add(tag)
                return True
        self.failures += 1
        return False
