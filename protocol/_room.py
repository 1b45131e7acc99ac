"""Rooms: where a participant's datagrams go, and who is in a room (presence).

This file knows the subject layout (``inkface.room.<room>.<participant>`` for datagrams,
``... .presence`` for presence), the name rules, the presence message format and the
roster's rules (join, heartbeat, leave, expiry); it knows nothing about NATS
connections, sockets, threads or clocks: every call that depends on time takes ``now``.
docs/rooms.md is the description.

Datagrams travel unchanged as the payload of their subject (the session rules apply as
over UDP). Presence is plain core NATS on its own subjects, not a JetStream KV bucket
(docs/rooms.md says why): a JSON object, at most ``PRESENCE_LIMIT`` bytes, sent on join,
every ``HEARTBEAT_S`` and on leave; with a room key it carries an HMAC tag, and a
receiver with a key ignores presence without a valid one.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import re
from dataclasses import dataclass
from typing import Any, Literal

from ._errors import ProtocolError

__all__ = [
    "CONNECT_OPTIONS",
    "EXPIRE_S",
    "HEARTBEAT_S",
    "PRESENCE_LIMIT",
    "ROOM_PREFIX",
    "ParticipantJoined",
    "ParticipantLeft",
    "ParticipantUpdated",
    "Presence",
    "RoomEvent",
    "RoomRoster",
    "RoomSubject",
    "check_name",
    "datagram_subject",
    "decode_presence",
    "encode_presence",
    "parse_subject",
    "presence_subject",
    "room_subscriptions",
]

CONNECT_OPTIONS: dict[str, Any] = {
    "allow_reconnect": True,
    "max_reconnect_attempts": -1,
    "reconnect_time_wait": 0.1,
    "connect_timeout": 1.0,
    "ping_interval": 1,
    "max_outstanding_pings": 2,
}
"""nats-py ``connect`` keywords of a live stream, the publisher's and the receiver's:
reconnect at once and for ever (the cluster's other nodes, learnt from the server, in
turn), short timeouts. The caller's own options (credentials) go on top."""

ROOM_PREFIX = "inkface.room"
PRESENCE_TOKEN = "presence"
HEARTBEAT_S = 0.5
"""A participant repeats its presence this often: a receiver that comes in late knows
everyone within one heartbeat, and a join shows within a second."""
EXPIRE_S = 3.0
"""A participant heard from (presence or datagram) no more recently than this is gone:
longer than a client's reconnection to another cluster node (under 2 s), so a node loss
is a hold, not a leave. Its face has eased to neutral by then (the playout's hold + ease)."""
PRESENCE_LIMIT = 512
"""Largest presence message (bytes)."""
NAME_LIMIT = 32
_NAME = re.compile(r"[A-Za-z0-9_-]+")
_TAG_BYTES = 8
_TAG_CONTEXT = b"inkface-presence-v1"
PresenceKind = Literal["join", "heartbeat", "leave"]
_KINDS: tuple[PresenceKind, ...] = ("join", "heartbeat", "leave")


def check_name(name: str, what: str = "participant name") -> str:
    """``name`` if it is a valid room or participant name (one NATS subject token:
    letters, digits, ``_`` and ``-``, 1..32 characters); ProtocolError naming it if not."""
    if not isinstance(name, str) or not name:
        raise ProtocolError(f"{what} is empty; use 1..{NAME_LIMIT} letters, digits, _ or -")
    if len(name) > NAME_LIMIT:
        raise ProtocolError(f"{what} {name[:40]!r} is {len(name)} characters, at most {NAME_LIMIT}")
    if not _NAME.fullmatch(name):
        raise ProtocolError(f"{what} {name!r} may hold only letters, digits, _ and -")
    if name == PRESENCE_TOKEN:
        raise ProtocolError(f"{what} {name!r} is reserved")
    return name


def datagram_subject(room: str, participant: str) -> str:
    """``inkface.room.<room>.<participant>``: where that participant's datagrams go."""
    return f"{ROOM_PREFIX}.{check_name(room, 'room name')}.{check_name(participant)}"


def presence_subject(room: str, participant: str) -> str:
    """``inkface.room.<room>.<participant>.presence``."""
    return f"{datagram_subject(room, participant)}.{PRESENCE_TOKEN}"


def room_subscriptions(room: str) -> tuple[str, str]:
    """(datagrams, presence) wildcard subjects of everyone in ``room``."""
    base = f"{ROOM_PREFIX}.{check_name(room, 'room name')}.*"
    return base, f"{base}.{PRESENCE_TOKEN}"


@dataclass(frozen=True, slots=True)
class RoomSubject:
    room: str
    participant: str
    presence: bool


def parse_subject(subject: str) -> RoomSubject:
    """A room subject -> its parts; ProtocolError for anything else."""
    parts = subject.split(".")
    prefix = ROOM_PREFIX.split(".")
    if parts[:2] != prefix or len(parts) not in (4, 5):
        raise ProtocolError(f"subject {subject[:80]!r} is not {ROOM_PREFIX}.<room>.<participant>")
    presence = len(parts) == 5
    if presence and parts[4] != PRESENCE_TOKEN:
        raise ProtocolError(f"subject {subject[:80]!r}: last token must be {PRESENCE_TOKEN!r}")
    return RoomSubject(check_name(parts[2], "room name"), check_name(parts[3]), presence)


@dataclass(frozen=True, slots=True)
class Presence:
    """One presence message: who, in which art set, at what stream rate."""

    kind: PresenceKind
    name: str
    artset: str | None = None
    """The art set the participant wants to be drawn in (a name; None: the receiver's)."""
    fps: float | None = None
    """The participant's stream rate (frames/s), when known."""


def _body(presence: Presence) -> dict[str, Any]:
    body: dict[str, Any] = {"v": 1, "kind": presence.kind, "name": presence.name}
    if presence.artset is not None:
        body["artset"] = presence.artset
    if presence.fps is not None:
        body["fps"] = round(float(presence.fps), 3)
    return body


def _tag(key: bytes, body: dict[str, Any]) -> str:
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
    return hmac.new(key, _TAG_CONTEXT + canonical, hashlib.sha256).digest()[:_TAG_BYTES].hex()


def encode_presence(presence: Presence, key: bytes | None = None) -> bytes:
    """The presence message's bytes (JSON), tagged with ``key`` when given."""
    check_name(presence.name)
    if presence.artset is not None:
        check_name(presence.artset, "art set name")
    body = _body(presence)
    if key is not None:
        body["tag"] = _tag(key, body)
    data = json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
    if len(data) > PRESENCE_LIMIT:
        raise ProtocolError(f"presence is {len(data)} bytes, at most {PRESENCE_LIMIT}")
    return data


def decode_presence(data: bytes, key: bytes | None = None) -> Presence:
    """Presence bytes -> Presence; ProtocolError naming what is wrong. With ``key`` the
    tag must be present and valid."""
    if len(data) > PRESENCE_LIMIT:
        raise ProtocolError(f"presence is {len(data)} bytes, at most {PRESENCE_LIMIT}")
    try:
        body = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as error:
        raise ProtocolError(f"presence is not JSON: {error}") from None
    if not isinstance(body, dict):
        raise ProtocolError("presence is not a JSON object")
    tag = body.pop("tag", None)
    presence = _presence_fields(body)
    valid = isinstance(tag, str) and key is not None and hmac.compare_digest(tag, _tag(key, body))
    if key is not None and not valid:
        raise ProtocolError(f"presence of {presence.name!r}: missing or wrong tag")
    return presence


def _presence_fields(body: dict[str, Any]) -> Presence:
    unknown = set(body) - {"v", "kind", "name", "artset", "fps"}
    if unknown:
        raise ProtocolError(f"presence has unknown field(s) {sorted(unknown)}")
    if body.get("v") != 1:
        raise ProtocolError(f"presence version is {body.get('v')!r}, expected 1")
    kind = body.get("kind")
    if kind not in _KINDS:
        raise ProtocolError(f"presence kind is {kind!r}, expected join, heartbeat or leave")
    name = check_name(body.get("name"))  # type: ignore[arg-type]
    artset = body.get("artset")
    if artset is not None:
        check_name(artset, "art set name")
    fps = body.get("fps")
    if fps is not None and not (
        isinstance(fps, int | float) and not isinstance(fps, bool) and 0 < fps <= 240
    ):
        raise ProtocolError(f"presence fps is {fps!r}, expected a number in (0, 240]")
    return Presence(kind, name, artset, None if fps is None else float(fps))


# -- the roster -------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ParticipantJoined:
    name: str
    artset: str | None


@dataclass(frozen=True, slots=True)
class ParticipantUpdated:
    """A participant announced another art set (or stream rate)."""

    name: str
    artset: str | None


@dataclass(frozen=True, slots=True)
class ParticipantLeft:
    name: str
    reason: Literal["leave", "expired"]


RoomEvent = ParticipantJoined | ParticipantUpdated | ParticipantLeft


@dataclass(slots=True)
class _Member:
    artset: str | None
    fps: float | None
    heard: float
    shown: bool


class RoomRoster:
    """Who is in the room, from presence and datagrams (time passed in).

    A participant is *shown* from its first decoded frame (``frame_decoded``): presence
    alone never puts a face on screen, so without the room key nothing of anyone is
    drawn. Presence gives its art set and rate; a leave removes it at once; silence
    (no presence, no datagram) for ``expire_s`` removes it (``expire(now)``).
    ``max_members`` bounds the roster; presence from more is ignored (``refused``).
    """

    def __init__(self, expire_s: float = EXPIRE_S, max_members: int = 64) -> None:
        if not (math.isfinite(expire_s) and expire_s > 0):
            raise ValueError(f"expire_s is {expire_s!r}, it must be positive")
        self.expire_s = expire_s
        self.max_members = max_members
        self.refused = 0
        self._members: dict[str, _Member] = {}

    @property
    def shown(self) -> list[str]:
        """The participants to draw, in the order they first showed."""
        return [name for name, member in self._members.items() if member.shown]

    def artset(self, name: str) -> str | None:
        member = self._members.get(name)
        return None if member is None else member.artset

    def fps(self, name: str) -> float | None:
        member = self._members.get(name)
        return None if member is None else member.fps

    def presence(self, presence: Presence, now: float) -> list[RoomEvent]:
        """Apply a presence message heard at ``now``."""
        member = self._members.get(presence.name)
        if presence.kind == "leave":
            return self._remove(presence.name, "leave") if member is not None else []
        if member is None:
            if len(self._members) >= self.max_members:
                self.refused += 1
                return []
            self._members[presence.name] = _Member(presence.artset, presence.fps, now, False)
            return []
        member.heard = max(member.heard, now)
        member.fps = presence.fps or member.fps
        if presence.artset != member.artset:
            member.artset = presence.artset
            return [ParticipantUpdated(presence.name, presence.artset)] if member.shown else []
        return []

    def heard(self, name: str, now: float) -> bool:
        """A datagram of ``name`` arrived (liveness); False when the roster is full."""
        member = self._members.get(name)
        if member is None:
            if len(self._members) >= self.max_members:
                self.refused += 1
                return False
            member = self._members[name] = _Member(None, None, now, False)
        member.heard = max(member.heard, now)
        return True

    def frame_decoded(self, name: str, now: float) -> list[RoomEvent]:
        """A frame of ``name`` decoded: shown from now on (a join the first time)."""
        if not self.heard(name, now):
            return []
        member = self._members[name]
        if member.shown:
            return []
        member.shown = True
        return [ParticipantJoined(name, member.artset)]

    def expire(self, now: float) -> list[RoomEvent]:
        """Remove everyone silent for ``expire_s`` at ``now``."""
        gone = [n for n, m in self._members.items() if now - m.heard >= self.expire_s]
        events: list[RoomEvent] = []
        for name in gone:
            events.extend(self._remove(name, "expired"))
        return events

    def silent_s(self, name: str, now: float) -> float | None:
        member = self._members.get(name)
        return None if member is None else now - member.heard

    def _remove(self, name: str, reason: Literal["leave", "expired"]) -> list[RoomEvent]:
        member = self._members.pop(name)
        return [ParticipantLeft(name, reason)] if member.shown else []
