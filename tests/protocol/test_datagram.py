"""Datagram codec v1: golden vectors (doc = files = codec), round trips, strictness, fuzz."""

from __future__ import annotations

import random
import re
from pathlib import Path

import pytest
from golden_vectors import DATA, DATAGRAMS, datagram_files, invalid_datagrams
from hypothesis import given, settings
from hypothesis import strategies as st

from inkface.protocol import (
    KIND_FAP,
    Datagram,
    DatagramHeader,
    DeltaFrame,
    HeldFrame,
    KeyFrame,
    ProtocolError,
    RawDatagram,
    ReceiverSession,
    RepeatFrame,
    StreamInfo,
    apply_frames,
    decode_datagram,
    delta_frame,
    encode_datagram,
    frame_records,
    join_datagram,
    refresh_index,
    split_datagram,
)
from inkface.protocol._datagram import FrameRecord

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"


def parse_or_refuse(data: bytes) -> Datagram | None:
    """The property every input must have: it parses canonically or raises ProtocolError."""
    try:
        datagram = decode_datagram(data)
    except ProtocolError:
        return None
    assert encode_datagram(datagram) == data
    return datagram


def doc_vectors() -> dict[str, str]:
    """name -> hex of every `| `name` | `hex` |` row in docs/protocol.md."""
    rows = re.findall(r"^\| `([a-z0-9_]+)` \| `([^`]*)` \|", DOC.read_text(), flags=re.M)
    return {name: ("" if text == "(empty)" else text.replace(" ", "")) for name, text in rows}


# --- golden vectors ----------------------------------------------------------------------


def test_committed_files_are_the_generated_vectors() -> None:
    for name, data in datagram_files().items():
        assert (DATA / name).read_bytes() == data, name


def test_doc_lists_every_vector_with_the_same_bytes() -> None:
    documented = doc_vectors()
    for name, data in datagram_files().items():
        assert documented[name.removesuffix(".bin")] == data.hex(), name


@pytest.mark.parametrize("name", sorted(DATAGRAMS))
def test_valid_vector_decodes_to_its_fields(name: str) -> None:
    data = (DATA / f"{name}.bin").read_bytes()
    assert decode_datagram(data) == DATAGRAMS[name]
    assert encode_datagram(DATAGRAMS[name]) == data


@pytest.mark.parametrize("name", sorted(invalid_datagrams()))
def test_invalid_vector_is_refused_with_a_message(name: str) -> None:
    data = (DATA / f"{name}.bin").read_bytes()
    fragment = invalid_datagrams()[name][1]
    with pytest.raises(ProtocolError, match=re.escape(fragment)):
        decode_datagram(data)


def test_the_key_vector_field_by_field() -> None:
    data = bytes.fromhex("44002a0bb800000003e8c039c02c2c2cacc1c02c00")
    raw = split_datagram(data)
    assert raw.header == DatagramHeader(kind=0, auth=False, key=True, count=1, seq=0)
    assert raw.stream == StreamInfo(stream_id=42, fps_centi=3000, clock=0, timestamp_ms=1000)
    assert raw.stream.fps == 30.0
    assert raw.body == bytes.fromhex("c039c02c2c2cacc1c02c00")
    assert raw.auth_tag is None


def test_the_stream_of_vectors_decodes_in_a_session() -> None:
    receiver = ReceiverSession()
    for i, name in enumerate(["key_neutral", "delta_small", "held"]):
        receiver.receive_datagram((DATA / f"{name}.bin").read_bytes(), i / 30)
    assert receiver.counters.frames_decoded == 3


# --- every truncation and every single-bit flip of every vector ---------------------------


@pytest.mark.parametrize("name", sorted(DATAGRAMS))
def test_every_truncation_is_refused(name: str) -> None:
    data = encode_datagram(DATAGRAMS[name])
    for size in range(len(data)):
        with pytest.raises(ProtocolError):
            decode_datagram(data[:size])


@pytest.mark.parametrize("name", sorted(DATAGRAMS))
def test_every_single_bit_flip_parses_canonically_or_is_refused(name: str) -> None:
    data = encode_datagram(DATAGRAMS[name])
    accepted = 0
    for bit in range(len(data) * 8):
        flipped = bytearray(data)
        flipped[bit // 8] ^= 0x80 >> (bit % 8)
        accepted += parse_or_refuse(bytes(flipped)) is not None
    assert accepted < len(data) * 8  # the version bits alone refuse some


def test_flips_in_the_version_kind_and_padding_are_always_refused() -> None:
    data = encode_datagram(DATAGRAMS["key_neutral"])
    for bit in (0, 1, 2):  # version high, version low, kind high
        flipped = bytes([data[0] ^ (0x80 >> bit)]) + data[1:]
        with pytest.raises(ProtocolError):
            decode_datagram(flipped)
    for bit in range(1, 8):  # the 7 padding bits of the last byte
        with pytest.raises(ProtocolError, match="padding"):
            decode_datagram(data[:-1] + bytes([data[-1] | (1 << (bit - 1))]))


# --- hypothesis: round trips and "parse or ProtocolError" ---------------------------------

codes = st.tuples(*[st.integers(0, 255)] * 10)
deltas = st.tuples(*[st.integers(-128, 127)] * 10)
streams = st.builds(
    StreamInfo,
    stream_id=st.integers(0, 255),
    fps_centi=st.integers(1, 0xFFFF),
    clock=st.integers(0, (1 << 24) - 1),
    timestamp_ms=st.integers(0, 0xFFFF),
)
later = st.one_of(
    st.builds(DeltaFrame, shift=st.integers(0, 3), deltas=deltas),
    st.just(HeldFrame()),
    st.just(RepeatFrame()),
)


def with_refresh_slot(frames: list[FrameRecord], seq: int, code: int) -> list[FrameRecord]:
    """The first delta frame of a delta datagram carries parameter seq % 16 absolute (if
    seq % 16 < 10)."""
    out = list(frames)
    slot = refresh_index(seq)
    if slot is None:
        return out
    for index, frame in enumerate(out):
        if isinstance(frame, DeltaFrame):
            deltas = tuple(0 if i == slot else d for i, d in enumerate(frame.deltas))
            out[index] = DeltaFrame(frame.shift, deltas, refresh=code)
            break
    return out


@st.composite
def datagrams(draw: st.DrawFn) -> Datagram:
    key = draw(st.booleans())
    seq = draw(st.integers(0, 127))
    frames = draw(st.lists(later, min_size=0 if key else 1, max_size=8 - int(key)))
    if key:
        frames.insert(0, KeyFrame(tracked=draw(st.booleans()), codes=draw(codes)))
    else:
        frames = with_refresh_slot(frames, seq, draw(st.integers(0, 255)))
    return Datagram(
        seq=seq,
        frames=tuple(frames),
        stream=draw(streams) if key else None,
        auth_tag=draw(st.none() | st.binary(min_size=4, max_size=4)),
    )


@settings(max_examples=500)
@given(datagrams())
def test_round_trip(datagram: Datagram) -> None:
    data = encode_datagram(datagram)
    assert decode_datagram(data) == datagram
    assert encode_datagram(decode_datagram(data)) == data


@settings(max_examples=1000)
@given(st.binary(max_size=64))
def test_random_bytes_parse_or_raise_protocol_error(data: bytes) -> None:
    parse_or_refuse(data)


@settings(max_examples=500)
@given(datagrams(), st.data())
def test_mutated_datagrams_parse_or_raise_protocol_error(
    datagram: Datagram, data: st.DataObject
) -> None:
    raw = bytearray(encode_datagram(datagram))
    for _ in range(data.draw(st.integers(1, 4))):
        action = data.draw(st.sampled_from(["flip", "set", "insert", "delete", "cut"]))
        position = data.draw(st.integers(0, max(0, len(raw) - 1)))
        if action == "flip" and raw:
            raw[position] ^= 1 << data.draw(st.integers(0, 7))
        elif action == "set" and raw:
            raw[position] = data.draw(st.integers(0, 255))
        elif action == "insert":
            raw.insert(position, data.draw(st.integers(0, 255)))
        elif action == "delete" and raw:
            del raw[position]
        elif action == "cut":
            del raw[position:]
    parse_or_refuse(bytes(raw))


@settings(max_examples=300)
@given(codes, codes, st.integers(0, 127))
def test_delta_frame_applies_exactly_and_is_cheapest(
    previous: tuple[int, ...], current: tuple[int, ...], seq: int
) -> None:
    slot = refresh_index(seq)
    frame = delta_frame(previous, current, slot)
    datagram = Datagram(seq=seq, frames=(frame,))
    fresh = 0 if slot is None else 1 << slot
    assert apply_frames(datagram, previous) == [(current, True, fresh)]
    sizes = [
        len(
            encode_datagram(Datagram(seq=seq, frames=(DeltaFrame(k, frame.deltas, frame.refresh),)))
        )
        for k in range(4)
    ]
    assert sizes[frame.shift] == min(sizes)


@settings(max_examples=200)
@given(
    codes, st.lists(st.tuples(codes, st.booleans()), min_size=1, max_size=8), st.integers(0, 127)
)
def test_frame_records_rebuild_the_frames_from_any_reference(
    previous: tuple[int, ...], pushed: list[tuple[tuple[int, ...], bool]], seq: int
) -> None:
    """Whatever the receiver had: after the refresh slot that parameter is the sender's."""
    frames, last = [], previous
    for codes_, tracked in pushed:  # an untracked frame holds the codes before it
        last = codes_ if tracked else last
        frames.append((last, tracked))
    records = frame_records(previous, frames, False, seq)
    datagram = decode_datagram(encode_datagram(Datagram(seq=seq, frames=records)))
    assert [(c, t) for c, t, _ in apply_frames(datagram, previous)] == frames
    slot = refresh_index(seq)
    wrong = tuple((c + 77) % 256 for c in previous)
    fresh = 0
    for (got, _, bits), (want, _) in zip(apply_frames(datagram, wrong), frames, strict=True):
        fresh |= bits
        if fresh:
            assert slot is not None and got[slot] == want[slot]
    carried = slot is not None and any(isinstance(r, DeltaFrame) for r in records)
    assert fresh == (1 << slot if carried and slot is not None else 0)


def test_refresh_slots_rotate_over_sixteen_sequence_numbers() -> None:
    assert [refresh_index(seq) for seq in range(32)] == [*range(10), *[None] * 6] * 2
    assert refresh_index(127) is None and refresh_index(112) == 0


def test_repeat_frame_is_two_bits_and_never_carries_the_refresh() -> None:
    codes_ = (10,) * 10
    records = frame_records(codes_, [(codes_, True), (codes_, True)], False, 3)
    assert records[0] == DeltaFrame(0, (0,) * 10, refresh=10)  # the refresh carrier
    assert records[1] == RepeatFrame()
    skipped = frame_records(codes_, [(codes_, True)], False, 3, refresh=False)
    assert skipped == (RepeatFrame(),)
    assert encode_datagram(Datagram(seq=3, frames=skipped)) == bytes([0x40, 0x03, 0x80])


# --- the seeded fuzz loop: >= 100,000 inputs ----------------------------------------------


def test_seeded_fuzz_loop() -> None:
    """100,000 inputs: random bytes, datagram-shaped random bytes, and mutated vectors."""
    rng = random.Random(20240601)
    seeds = [encode_datagram(d) for d in DATAGRAMS.values()]
    accepted = refused = 0
    receiver = ReceiverSession()
    for i in range(100_000):
        kind = i % 4
        if kind == 0:
            data = rng.randbytes(rng.randrange(0, 24))
        elif kind == 1:  # a plausible header (version 1, kind 0), random rest
            data = bytes([0x40 | rng.randrange(0, 16), rng.randrange(256)]) + rng.randbytes(
                rng.randrange(1, 30)
            )
        else:
            data = bytearray(rng.choice(seeds))
            for _ in range(rng.randrange(1, 4)):
                position = rng.randrange(len(data))
                data[position] ^= 1 << rng.randrange(8)
            if rng.random() < 0.2:
                del data[rng.randrange(len(data)) :]
            data = bytes(data)
        if parse_or_refuse(data) is None:
            refused += 1
        else:
            accepted += 1
        if i % 10 == 0:
            receiver.receive_datagram(data, i / 1000)  # never raises
    assert accepted + refused == 100_000
    assert accepted > 10_000 and refused > 10_000
    assert receiver.counters.datagrams == 10_000


# --- messages and encoder checks ----------------------------------------------------------


def test_messages_name_field_value_and_limit() -> None:
    with pytest.raises(ProtocolError, match=r"datagram is 1 bytes, the shortest is 3"):
        decode_datagram(b"\x40")
    with pytest.raises(
        ProtocolError, match=r"field version is 2, this receiver speaks only version 1"
    ):
        decode_datagram(b"\x80\x00\x00")
    with pytest.raises(ProtocolError, match=r"field kind is 3, it must be 0 .* or 1"):
        decode_datagram(b"\x70\x00\x00")
    with pytest.raises(ProtocolError, match=r"field seq is 128, it must be 0..127"):
        encode_datagram(Datagram(seq=128, frames=(HeldFrame(),)))
    with pytest.raises(ProtocolError, match=r"field count is 9, it must be 1..8"):
        encode_datagram(Datagram(seq=0, frames=(HeldFrame(),) * 9))
    with pytest.raises(ProtocolError, match=r"field deltas\[3\] is 200, it must be -128..127"):
        encode_datagram(
            Datagram(seq=0, frames=(DeltaFrame(0, (0, 0, 0, 200, 0, 0, 0, 0, 0, 0), 0),))
        )
    with pytest.raises(ProtocolError, match=r"field shift is 4, it must be 0..3"):
        encode_datagram(Datagram(seq=0, frames=(DeltaFrame(4, (0,) * 10, 0),)))
    with pytest.raises(ProtocolError, match="frame 0 refresh is None, the first delta frame"):
        encode_datagram(Datagram(seq=0, frames=(DeltaFrame(0, (0,) * 10),)))
    with pytest.raises(ProtocolError, match=r"frame 1 refresh is 5, only the first delta"):
        frames = (DeltaFrame(0, (0,) * 10, 1), DeltaFrame(0, (0,) * 10, 5))
        encode_datagram(Datagram(seq=0, frames=frames))
    with pytest.raises(ProtocolError, match=r"frame 0 delta 2 is 1, it must be 0"):
        encode_datagram(Datagram(seq=2, frames=(DeltaFrame(0, (0, 0, 1) + (0,) * 7, 9),)))
    with pytest.raises(ProtocolError, match=r"frame 0 refresh is 256, it must be 0..255"):
        encode_datagram(Datagram(seq=0, frames=(DeltaFrame(0, (0,) * 10, 256),)))
    with pytest.raises(ProtocolError, match="KeyFrame comes first in a key datagram"):
        stream = StreamInfo(0, 3000, 0, 0)
        encode_datagram(Datagram(seq=0, frames=(HeldFrame(),), stream=stream))
    with pytest.raises(ProtocolError, match="KeyFrame comes first in a key datagram"):
        encode_datagram(Datagram(seq=0, frames=(KeyFrame(True, (0,) * 10),)))
    with pytest.raises(ProtocolError, match="field auth_tag is 3 bytes, it must be 4"):
        encode_datagram(Datagram(seq=0, frames=(HeldFrame(),), auth_tag=b"abc"))


def test_apply_frames_needs_a_reference_for_deltas() -> None:
    with pytest.raises(ProtocolError, match="without a reference"):
        apply_frames(Datagram(seq=0, frames=(HeldFrame(),)), None)


def test_split_and_join_carry_other_kinds() -> None:
    header = DatagramHeader(kind=KIND_FAP, auth=True, key=False, count=3, seq=9)
    raw = RawDatagram(header, None, b"\x12\x34", b"tag!")
    data = join_datagram(raw)
    # version 01, kind 01, A 1, K 0, count-1 = 010, seq 0001001
    assert data[:2] == bytes([0b0101_1001, 0b0000_1001]) and data[2:] == b"\x124tag!"
    assert split_datagram(data) == raw
    with pytest.raises(ProtocolError, match=r"field kind is 1 \(FAP frames\)"):
        decode_datagram(data)
