"""Room subjects, names, presence and the roster (protocol._room), time made up."""

from __future__ import annotations

import pytest

from inkface.protocol import (
    ParticipantJoined,
    ParticipantLeft,
    ParticipantUpdated,
    Presence,
    ProtocolError,
    RoomRoster,
    check_room_name,
    datagram_subject,
    decode_presence,
    encode_presence,
    parse_subject,
    presence_subject,
    room_subscriptions,
)

KEY = b"0123456789abcdef0123"


def test_subjects_round_trip() -> None:
    assert datagram_subject("lab", "alice") == "inkface.room.lab.alice"
    assert presence_subject("lab", "alice") == "inkface.room.lab.alice.presence"
    assert room_subscriptions("lab") == ("inkface.room.lab.*", "inkface.room.lab.*.presence")
    parsed = parse_subject("inkface.room.lab.alice.presence")
    assert (parsed.room, parsed.participant, parsed.presence) == ("lab", "alice", True)
    assert not parse_subject("inkface.room.lab.alice").presence


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("", "is empty"),
        ("a.b", "only letters"),
        ("a*", "only letters"),
        ("x" * 33, "at most 32"),
        ("presence", "reserved"),
    ],
)
def test_bad_names_are_refused_with_a_reason(name: str, message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        check_room_name(name)


@pytest.mark.parametrize(
    "subject", ["inkface.room.lab", "other.room.lab.a", "inkface.room.lab.a.b"]
)
def test_foreign_subjects_are_refused(subject: str) -> None:
    with pytest.raises(ProtocolError):
        parse_subject(subject)


def test_presence_round_trip_with_and_without_key() -> None:
    presence = Presence("join", "alice", "blue", 30.0)
    assert decode_presence(encode_presence(presence)) == presence
    assert decode_presence(encode_presence(presence, KEY), KEY) == presence
    with pytest.raises(ProtocolError, match="missing or wrong tag"):
        decode_presence(encode_presence(presence), KEY)
    with pytest.raises(ProtocolError, match="missing or wrong tag"):
        decode_presence(encode_presence(presence, b"another key of 16+ bytes"), KEY)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"\xff", "not JSON"),
        (b"[]", "not a JSON object"),
        (b'{"v":2,"kind":"join","name":"a"}', "version"),
        (b'{"v":1,"kind":"hello","name":"a"}', "kind"),
        (b'{"v":1,"kind":"join","name":"a","fps":0}', "fps"),
        (b'{"v":1,"kind":"join","name":"a","extra":1}', "unknown"),
        (b'{"v":1,"kind":"join","name":"a","artset":"../x"}', "only letters"),
        (b"x" * 600, "at most 512"),
    ],
)
def test_bad_presence_is_a_protocol_error(data: bytes, message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        decode_presence(data)


def test_roster_shows_on_first_frame_not_on_presence() -> None:
    roster = RoomRoster(expire_s=3.0)
    assert roster.presence(Presence("join", "alice", "blue"), 0.0) == []
    assert roster.shown == []
    assert roster.frame_decoded("alice", 0.1) == [ParticipantJoined("alice", "blue")]
    assert roster.frame_decoded("alice", 0.2) == []
    assert roster.shown == ["alice"]
    assert roster.presence(Presence("heartbeat", "alice", "ink"), 0.5) == [
        ParticipantUpdated("alice", "ink")
    ]


def test_roster_leave_and_expiry() -> None:
    roster = RoomRoster(expire_s=3.0)
    roster.frame_decoded("alice", 0.0)
    roster.frame_decoded("bob", 0.0)
    assert roster.presence(Presence("leave", "alice"), 0.5) == [ParticipantLeft("alice", "leave")]
    roster.heard("bob", 1.0)
    assert roster.expire(3.9) == []
    assert roster.expire(4.0) == [ParticipantLeft("bob", "expired")]
    assert roster.shown == []


def test_roster_is_bounded() -> None:
    roster = RoomRoster(max_members=2)
    assert roster.heard("a", 0.0) and roster.heard("b", 0.0)
    assert not roster.heard("c", 0.0)
    assert roster.frame_decoded("c", 0.0) == []
    assert roster.refused == 2
