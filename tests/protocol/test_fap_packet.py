"""FAP frame bodies and FAP datagrams: vectors, strictness, round trips, fuzzing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inkface.protocol import ProtocolError, dequantise, quantise
from inkface.protocol._bits import BitWriter
from inkface.protocol._datagram import KIND_FAP, StreamInfo, split_datagram
from inkface.protocol._fap import FAP_UNITS, NEUTRAL_ON_GRID
from inkface.protocol._fap_packet import (
    FAP_STEPS,
    STREAM_FAPS,
    FapDatagram,
    FapFrame,
    decode_fap_datagram,
    decode_fap_frame,
    encode_fap_datagram,
    encode_fap_frame,
    fap_frame_bits,
    fap_frame_from_parameters,
    parameters_from_fap_frame,
)

N = NEUTRAL_ON_GRID  # the default calibration's neutral face
_CLOSED = N.copy()
_CLOSED[[2, 3, 9]] = [N[2] + 0.1, 0.0, N[9] + 0.2]  # tilted, left eye shut, mouth open

# Test vectors of docs/protocol.md "FAP frames" (hex of the bytes).
FRAME_VECTORS = {
    "neutral": (fap_frame_from_parameters(N), "6000000000000000000000000000201cc0"),
    "blink_tilt_open": (fap_frame_from_parameters(_CLOSED), "6334000cc000000009c00ec80000201cc0"),
    "explicit": (FapFrame(((3, 320), (50, -2560))), "0200000000000400000a3f60"),
}
DATAGRAM_VECTORS = {
    "one_frame": (
        FapDatagram(5, (fap_frame_from_parameters(N),)),
        "5005b000000000000000000000000000100e60",
    ),
    "key_two_frames": (
        FapDatagram(
            127, (fap_frame_from_parameters(_CLOSED), None), StreamInfo(7, 3000, 1000, 4660)
        ),
        "54ff070bb80003e81234b19a00066000000004e007640000100e60",
    ),
}


def _step(number: int) -> int:
    return FAP_STEPS[FAP_UNITS[number - 1]]


@st.composite
def fap_frames(draw: st.DrawFn) -> FapFrame:
    if draw(st.booleans()):
        numbers = list(STREAM_FAPS)
    else:
        numbers = sorted(draw(st.sets(st.integers(3, 68), max_size=20)))
    faps = tuple((n, draw(st.integers(-511, 511)) * _step(n)) for n in numbers)
    position = draw(st.none() | st.tuples(st.integers(0, 255), st.integers(0, 255)))
    return FapFrame(faps, position)


@st.composite
def fap_datagrams(draw: st.DrawFn) -> FapDatagram:
    frames = tuple(draw(st.lists(st.none() | fap_frames(), min_size=1, max_size=8)))
    stream = draw(
        st.none()
        | st.builds(
            StreamInfo,
            st.integers(0, 255),
            st.integers(1, 65535),
            st.integers(0, 2**24 - 1),
            st.integers(0, 65535),
        )
    )
    tag = draw(st.none() | st.binary(min_size=4, max_size=4))
    return FapDatagram(draw(st.integers(0, 127)), frames, stream, tag)


@pytest.mark.parametrize("name", sorted(FRAME_VECTORS))
def test_frame_vectors(name: str) -> None:
    frame, hex_ = FRAME_VECTORS[name]
    assert encode_fap_frame(frame).hex() == hex_
    assert decode_fap_frame(bytes.fromhex(hex_)) == frame


@pytest.mark.parametrize("name", sorted(DATAGRAM_VECTORS))
def test_datagram_vectors(name: str) -> None:
    datagram, hex_ = DATAGRAM_VECTORS[name]
    data = bytes.fromhex(hex_)
    assert encode_fap_datagram(datagram).hex() == hex_
    assert decode_fap_datagram(data) == datagram
    assert split_datagram(data).header.kind == KIND_FAP


def test_bits_per_frame() -> None:
    frame = fap_frame_from_parameters(N)
    assert fap_frame_bits(frame) == 4 + 11 * 10 + 16 == 130
    assert len(encode_fap_frame(frame)) == 17
    assert fap_frame_bits(FapFrame(((3, 8),))) == 4 + 68 + 10
    assert len(encode_fap_datagram(FapDatagram(0, (frame,)))) == 2 + 17  # 1 + 130 bits in 17 bytes


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 255), min_size=10, max_size=10))
def test_parameters_survive_the_packet_exactly(codes: list[int]) -> None:
    array = np.array(codes, np.uint8)
    frame = decode_fap_frame(encode_fap_frame(fap_frame_from_parameters(dequantise(array))))
    assert (quantise(parameters_from_fap_frame(frame)) == array).all()


def test_without_position_the_head_rotation_proxy_is_used() -> None:
    params = N.copy()
    params[:2] = [0.55, 0.5]
    frame = fap_frame_from_parameters(params, faps=STREAM_FAPS, position=False)
    assert frame.position is None
    assert parameters_from_fap_frame(frame)[:2] == pytest.approx(N[:2])  # 48/49 not carried
    numbers = tuple(sorted(STREAM_FAPS + (48, 49)))
    moved = parameters_from_fap_frame(
        fap_frame_from_parameters(params, faps=numbers, position=False)
    )
    assert moved[:2] == pytest.approx([0.55, 0.5], abs=0.002)


@settings(max_examples=400, deadline=None)
@given(fap_frames())
def test_frame_round_trip(frame: FapFrame) -> None:
    data = encode_fap_frame(frame)
    assert decode_fap_frame(data) == frame
    assert len(data) == (fap_frame_bits(frame) + 7) // 8


@settings(max_examples=300, deadline=None)
@given(fap_datagrams())
def test_datagram_round_trip(datagram: FapDatagram) -> None:
    data = encode_fap_datagram(datagram)
    assert decode_fap_datagram(data) == datagram
    assert encode_fap_datagram(decode_fap_datagram(data)) == data


def _parse_or_error(data: bytes) -> None:
    try:
        frame = decode_fap_frame(data)
    except ProtocolError:
        pass
    else:
        assert encode_fap_frame(frame) == data  # canonical: every accepted body re-encodes
    try:
        datagram = decode_fap_datagram(data)
    except ProtocolError:
        pass
    else:
        assert encode_fap_datagram(datagram) == data


@settings(max_examples=1000, deadline=None)
@given(st.binary(max_size=64))
def test_random_bytes_parse_or_raise(data: bytes) -> None:
    _parse_or_error(data)


ALL_VECTORS = [(decode_fap_frame, bytes.fromhex(h)) for _, h in FRAME_VECTORS.values()] + [
    (decode_fap_datagram, bytes.fromhex(h)) for _, h in DATAGRAM_VECTORS.values()
]


@pytest.mark.parametrize(("decode", "data"), ALL_VECTORS, ids=lambda v: getattr(v, "__name__", "v"))
def test_every_truncation_and_bit_flip(decode: object, data: bytes) -> None:
    assert callable(decode)
    for end in range(len(data)):
        with pytest.raises(ProtocolError):
            decode(data[:end])
        _parse_or_error(data[:end])
    for bit in range(len(data) * 8):
        flipped = bytearray(data)
        flipped[bit // 8] ^= 0x80 >> (bit % 8)
        _parse_or_error(bytes(flipped))


@pytest.mark.parametrize(
    ("hex_", "message"),
    [
        ("c0", "FAP mask kind is 3, only 0 (explicit) and 1 (inkface set) exist"),
        ("10", "FAP reserved bit is 1, it must be 0"),
        ("0800000000000000000", "FAP mask sets FAP 1; high-level FAPs 1 and 2 are not carried"),
        (
            "6000000000000000000000000000201cc1",
            "FAP frame body padding bits are 0b000001, they must be zero",
        ),
        ("6000000000000000000000000000201cc000", "FAP frame body has 1 trailing byte(s)"),
        ("60000000", "FAP frame body ends inside field FAP 21 value: it needs bit 34 of 32"),
        ("0200000000000400000a3f6000", "trailing"),
    ],
)
def test_decoder_messages(hex_: str, message: str) -> None:
    with pytest.raises(ProtocolError, match=message.replace("(", r"\(").replace(")", r"\)")):
        decode_fap_frame(bytes.fromhex(hex_.ljust(2 * ((len(hex_) + 1) // 2), "0")))


def test_canonical_refusals() -> None:
    writer = BitWriter()
    writer.write(0, 4)  # kind 0 (explicit), no position, reserved 0
    writer.write(sum(1 << (68 - n) for n in STREAM_FAPS), 68)
    writer.write(0, 10 * len(STREAM_FAPS))
    with pytest.raises(ProtocolError, match="mask kind 1 is the only encoding of that set"):
        decode_fap_frame(writer.getvalue())
    writer = BitWriter()
    writer.write(0, 4)
    writer.write(1 << (68 - 3), 68)
    writer.write(0x200, 10)  # code -512
    with pytest.raises(ProtocolError, match="FAP 3 code is -512, the limit is -511"):
        decode_fap_frame(writer.getvalue())


def test_encoder_refusals() -> None:
    with pytest.raises(ProtocolError, match="FAP 3 value 5 is not a multiple of its step 8"):
        encode_fap_frame(FapFrame(((3, 5),)))
    with pytest.raises(ProtocolError, match="within \\+-4088"):
        encode_fap_frame(FapFrame(((3, 8 * 512),)))
    with pytest.raises(ProtocolError, match="FAP frame lists FAP 2 after FAP 2"):
        encode_fap_frame(FapFrame(((2, 0),)))
    with pytest.raises(ProtocolError, match="FAP frame lists FAP 19 after FAP 20"):
        encode_fap_frame(FapFrame(((20, 0), (19, 0))))
    with pytest.raises(ProtocolError, match="position codes are \\(256, 0\\)"):
        encode_fap_frame(FapFrame((), (256, 0)))
    with pytest.raises(ProtocolError, match="field count is 0"):
        encode_fap_datagram(FapDatagram(0, ()))
    parameter_datagram = bytes.fromhex("4005") + bytes(11)
    with pytest.raises(ProtocolError, match="field kind is 0, this decoder reads kind 1"):
        decode_fap_datagram(parameter_datagram)


def test_receiver_session_renders_fap_datagrams_as_parameter_frames() -> None:
    from inkface.protocol._events import FrameReceived
    from inkface.protocol._fap_packet import FapBodyDecoder
    from inkface.protocol._session import ReceiverSession

    rng = np.random.default_rng(8)
    codes = rng.integers(0, 256, (6, 10)).astype(np.uint8)
    frames = [fap_frame_from_parameters(dequantise(c)) for c in codes]
    session = ReceiverSession(body_decoders={KIND_FAP: FapBodyDecoder()})
    stream = StreamInfo(3, 3000, 0, 0)
    datagrams = [
        FapDatagram(0, (frames[0], frames[1]), stream),
        FapDatagram(1, (frames[2], None)),  # as many frames as the key (docs/protocol.md 4.1)
        FapDatagram(2, (frames[4], frames[5])),
    ]
    events = []
    for index, datagram in enumerate(datagrams):
        events += session.receive_datagram(encode_fap_datagram(datagram), now=index / 30)
    received = [e for e in events if isinstance(e, FrameReceived)]
    assert [e.tracked for e in received] == [True, True, True, False, True, True]
    expected = [codes[0], codes[1], codes[2], codes[2], codes[4], codes[5]]
    assert [tuple(e.codes) for e in received] == [tuple(int(v) for v in c) for c in expected]


def test_every_code_of_every_parameter_survives_the_packet() -> None:
    """Exhaustive: each parameter drives its own FAPs, so 10 x 256 cases cover 256**10."""
    base = quantise(N)
    for index in range(10):
        for code in range(256):
            codes = base.copy()
            codes[index] = code
            frame = decode_fap_frame(encode_fap_frame(fap_frame_from_parameters(dequantise(codes))))
            assert (quantise(parameters_from_fap_frame(frame)) == codes).all(), (index, code)


def test_docs_carry_the_vectors() -> None:
    docs = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    section = docs[docs.index("## 7. FAPs") : docs.index("## 8.")]
    for _, hex_ in (*FRAME_VECTORS.values(), *DATAGRAM_VECTORS.values()):
        assert f"`{hex_}`" in section
