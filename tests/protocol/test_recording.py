""".ifp recordings: golden files, round trips, truncation, refusal, streaming in chunks."""

from __future__ import annotations

import contextlib
import os
import re
import struct
import zlib
from pathlib import Path

import msgpack
import numpy as np
import pytest
from golden_vectors import DATA, recordings
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from inkface.protocol import (
    EXTRA_LIMIT,
    MAX_FPS,
    MAX_GAP_MS,
    MIN_FPS,
    NEUTRAL,
    ProtocolError,
    RecordedFrame,
    Recording,
    RecordingDecoder,
    RecordingEncoder,
    RecordingEnd,
    RecordingExtra,
    RecordingHeader,
    RecordingTruncated,
    iter_recording_bytes,
    quantise,
    read_recording,
    recording_bytes,
    recording_from_bytes,
    write_recording,
)

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"
NEUTRAL_CODES = tuple(int(c) for c in quantise(NEUTRAL))
MOVED = (129, 115, 127, 88, 88, 91, 91, 131, 125, 93)


def small() -> Recording:
    return Recording(
        fps=30.0,
        codes=np.array([NEUTRAL_CODES, MOVED, MOVED], dtype=np.uint8),
        tracked=np.array([True, True, False]),
        metadata={"source": "test"},
        times=np.array([0.0, 0.033, 0.067]),
    )


def doc_block(name: str) -> bytes:
    """The bytes of the ```ifp NAME block in docs/protocol.md (hex before each '#')."""
    match = re.search(rf"```ifp {re.escape(name)}\n(.*?)```", DOC.read_text(), flags=re.S)
    assert match, name
    text = "".join(line.split("#")[0] for line in match.group(1).splitlines())
    return bytes.fromhex(text)


# --- golden files ------------------------------------------------------------------------


def test_committed_files_are_the_generated_vectors() -> None:
    for name, (data, _) in recordings().items():
        assert (DATA / name).read_bytes() == data, name


def test_doc_vector_is_the_file_and_the_encoder_output() -> None:
    data = (DATA / "rec_small.ifp").read_bytes()
    assert doc_block("rec_small.ifp") == data
    assert recording_bytes(small()) == data


def test_small_file_reads_back() -> None:
    recording = read_recording(DATA / "rec_small.ifp")
    assert recording.fps == 30.0 and recording.metadata == {"source": "test"}
    assert recording.codes.tolist() == [list(NEUTRAL_CODES), list(MOVED), list(MOVED)]
    assert recording.tracked.tolist() == [True, True, False]
    assert recording.frame_times().tolist() == [0.0, 0.033, 0.067]
    assert not recording.truncated
    assert recording.parameters()[0] == pytest.approx(NEUTRAL, abs=0.0032)


def test_truncated_file_gives_every_whole_frame() -> None:
    recording = read_recording(DATA / "rec_small_truncated.ifp")
    assert recording.truncated and len(recording) == 2


@pytest.mark.parametrize(
    "name", sorted(n for n, (_, f) in recordings().items() if f not in ("", "truncated"))
)
def test_invalid_files_are_refused_naming_the_file(name: str) -> None:
    fragment = recordings()[name][1]
    with pytest.raises(ProtocolError, match=re.escape(fragment)) as info:
        read_recording(DATA / name)
    assert str(info.value).startswith(str(DATA / name))


def test_not_an_ifp_message() -> None:
    with pytest.raises(ProtocolError, match=r"not an \.ifp recording: it starts with 52 49 46 46"):
        recording_from_bytes(b"RIFF\x24\x00\x00\x00WAVEfmt ")
    with pytest.raises(ProtocolError, match="not an .ifp recording: 0 bytes"):
        recording_from_bytes(b"")
    decoder = RecordingDecoder()
    with pytest.raises(ProtocolError, match="not an .ifp"):
        decoder.feed(b"{")  # refused at the first byte that differs


# --- every truncation, every bit flip -----------------------------------------------------


def test_every_truncation() -> None:
    data = recording_bytes(small())
    header_end = data.index(bytes([1, *NEUTRAL_CODES]))
    for size in range(len(data)):
        if size < header_end:
            with pytest.raises(ProtocolError):
                recording_from_bytes(data[:size])
            continue
        recording = recording_from_bytes(data[:size])
        assert recording.truncated
        assert len(recording) == (size - header_end) // 15
    assert not recording_from_bytes(data).truncated


def test_every_single_bit_flip_is_refused_or_reads() -> None:
    data = recording_bytes(small())
    refused = 0
    for bit in range(len(data) * 8):
        flipped = bytearray(data)
        flipped[bit // 8] ^= 0x80 >> (bit % 8)
        try:
            recording_from_bytes(bytes(flipped))
        except ProtocolError:
            refused += 1
    assert refused == len(data) * 8  # the CRC catches every flip the structure does not


@settings(max_examples=300)
@given(st.binary(max_size=200), st.integers(0, 199))
def test_random_and_spliced_bytes_parse_or_raise_protocol_error(junk: bytes, cut: int) -> None:
    good = recording_bytes(small())
    for data in (junk, good[:cut] + junk, good + junk):
        with contextlib.suppress(ProtocolError):
            recording_from_bytes(data)


# --- round trips and streaming ------------------------------------------------------------


@st.composite
def recordings_st(draw: st.DrawFn) -> Recording:
    n = draw(st.integers(0, 40))
    codes = draw(hnp.arrays(np.uint8, (n, 10)))
    tracked = draw(hnp.arrays(np.bool_, (n,)))
    steps = draw(hnp.arrays(np.int64, (n,), elements=st.integers(0, 100)))
    return Recording(
        fps=draw(st.sampled_from([30.0, 15.0, 10.0, 25.0, 12.5, 29.97])),
        codes=codes,
        tracked=tracked,
        metadata=draw(
            st.dictionaries(
                st.text(max_size=8),
                st.integers(-(2**63), 2**63 - 1) | st.text(max_size=8),
                max_size=3,
            )
        ),
        times=np.cumsum(steps) / 1000.0,
    )


@settings(max_examples=60, deadline=None)
@given(recordings_st(), st.sampled_from([1, 2, 7, 15, 64, 4096]))
def test_round_trip_through_chunks(recording: Recording, chunk: int) -> None:
    data = recording_bytes(recording)
    decoder = RecordingDecoder()
    items = []
    for start in range(0, len(data), chunk):
        items += decoder.feed(data[start : start + chunk])
    items += decoder.close()
    assert items[0] == RecordingHeader(fps=recording.fps, metadata=recording.metadata)
    assert items[-1] == RecordingEnd(frames=len(recording))
    frames = [i for i in items if isinstance(i, RecordedFrame)]
    assert [f.codes for f in frames] == [tuple(c) for c in recording.codes.tolist()]
    assert [f.tracked for f in frames] == recording.tracked.tolist()
    assert [f.index for f in frames] == list(range(len(recording)))
    back = recording_from_bytes(data)
    assert np.array_equal(back.codes, recording.codes)
    assert back.times is not None and recording.times is not None
    assert np.allclose(back.times, recording.times)


def test_pipe_stream_reports_truncation_after_the_frames() -> None:
    data = recording_bytes(small())
    decoder = RecordingDecoder()
    items = decoder.feed(data[:-20])
    assert [type(i) for i in items] == [RecordingHeader, RecordedFrame, RecordedFrame]
    assert decoder.close() == [
        RecordingTruncated(frames=2, partial_bytes=4)
    ]  # 20 = 9 (end) + 11 of frame 3


def test_encoder_pieces_and_default_times() -> None:
    encoder = RecordingEncoder(10.0, {"profile": "x"})
    pieces = (
        [encoder.header()]
        + [encoder.frame(NEUTRAL_CODES, True) for _ in range(3)]
        + [encoder.end()]
    )
    recording = recording_from_bytes(b"".join(pieces))
    assert recording.frame_times().tolist() == [0.0, 0.1, 0.2]
    with pytest.raises(ProtocolError, match="state 'done'"):
        encoder.frame(NEUTRAL_CODES, True)
    with pytest.raises(ProtocolError, match="non-decreasing"):
        encoder = RecordingEncoder(10.0)
        encoder.header()
        encoder.frame(NEUTRAL_CODES, True, 1.0)
        encoder.frame(NEUTRAL_CODES, True, 0.5)
    assert b"".join(iter_recording_bytes(small())) == recording_bytes(small())


def test_write_is_atomic_and_replaces(tmp_path: Path) -> None:
    path = tmp_path / "rec.ifp"
    path.write_bytes(b"old")
    write_recording(path, small())
    assert read_recording(path).metadata == {"source": "test"}
    assert sorted(os.listdir(tmp_path)) == ["rec.ifp"]  # no temporary file left
    with pytest.raises(ProtocolError, match="not msgpack-able"):
        write_recording(
            path, Recording(30.0, np.zeros((1, 10), np.uint8), np.ones(1, bool), {"x": object()})
        )
    assert read_recording(path).metadata == {"source": "test"}  # the old file is intact
    assert sorted(os.listdir(tmp_path)) == ["rec.ifp"]


def test_recording_validation_and_from_parameters() -> None:
    with pytest.raises(ProtocolError, match=r"codes have shape \(3, 9\)"):
        Recording(30.0, np.zeros((3, 9), np.uint8), np.ones(3, bool))
    with pytest.raises(ProtocolError, match="fps is 0, it must be a number in 1..1000"):
        Recording(0, np.zeros((1, 10), np.uint8), np.ones(1, bool))
    with pytest.raises(ProtocolError, match="tracked has shape"):
        Recording(30.0, np.zeros((2, 10), np.uint8), np.ones(3, bool))
    values = np.tile(NEUTRAL, (4, 1))
    values[1] = np.nan
    values[2, 0] = 0.75
    recording = Recording.from_parameters(30.0, values)
    assert recording.tracked.tolist() == [True, False, True, True]
    assert recording.codes[1].tolist() == list(NEUTRAL_CODES)  # held: last tracked
    assert recording.codes[2, 0] == quantise(values[2])[0]


def _with_header(header: object, raw: bytes | None = None) -> bytes:
    body = raw if raw is not None else msgpack.packb(header)
    return b"\x89IFP\r\n\x1a\n" + struct.pack(">BH", 1, len(body)) + body


@pytest.mark.parametrize(
    ("header", "fragment"),
    [
        ([30.0], "header is a msgpack list, it must be a map"),
        ({"fps": 30.0, "units": "inkface-params-1"}, "header keys are ['fps', 'units']"),
        (
            {"fps": 0, "units": "inkface-params-1", "metadata": {}},
            "fps is 0, it must be a number in 1..1000",
        ),
        ({"fps": True, "units": "inkface-params-1", "metadata": {}}, "fps is True"),
        ({"fps": 30.0, "units": "mm", "metadata": {}}, "field units is 'mm'"),
        ({"fps": 30.0, "units": "inkface-params-1", "metadata": [1]}, "field metadata is list [1]"),
        ({"fps": 30.0, "units": "inkface-params-1", "metadata": {b"k": 1}}, "map with str keys"),
    ],
)
def test_bad_headers_are_refused(header: object, fragment: str) -> None:
    with pytest.raises(ProtocolError, match=re.escape(fragment)):
        recording_from_bytes(_with_header(header))


def test_header_that_is_not_msgpack_is_refused() -> None:
    with pytest.raises(ProtocolError, match="not valid msgpack"):
        recording_from_bytes(_with_header(None, raw=b"\xc1"))
    with pytest.raises(ProtocolError, match="header_length is 0"):
        recording_from_bytes(_with_header(None, raw=b""))
    with pytest.raises(ProtocolError, match="ends inside its header"):
        recording_from_bytes(_with_header({"fps": 30.0})[:-1])


# --- playable recordings, the extra record, errors naming the output (issue 22) -----------


def _frames_at(*ms: int, fps: float = 30.0) -> bytes:
    header = msgpack.packb({"fps": fps, "units": "inkface-params-1", "metadata": {}})
    data = b"\x89IFP\r\n\x1a\n" + struct.pack(">BH", 1, len(header)) + header
    for t in ms:
        data += struct.pack(">B10sI", 1, bytes(NEUTRAL_CODES), t)
    return data + struct.pack(">BII", 0xFF, len(ms), zlib.crc32(data))


def test_a_gap_over_60_s_is_refused_by_decoder_encoder_and_value() -> None:
    # was: a valid 97-byte file (frames at 0 and 0xffffffff ms) rendered 128.8 M frames
    with pytest.raises(ProtocolError) as info:
        recording_from_bytes(_frames_at(0, 0xFFFFFFFF))
    assert str(info.value) == (
        "frame 1 field time_ms is 4294967295, 4294967295 ms after the previous frame; "
        "the longest gap is 60000 ms"
    )
    with pytest.raises(ProtocolError, match="60001 ms after the start; the longest gap"):
        recording_from_bytes(_frames_at(60_001))
    assert len(recording_from_bytes(_frames_at(60_000, 120_000, 120_000))) == 3
    encoder = RecordingEncoder(30.0)
    encoder.header()
    encoder.frame(NEUTRAL_CODES, True, 1.0)
    with pytest.raises(ProtocolError, match="61001 ms after the previous frame"):
        encoder.frame(NEUTRAL_CODES, True, 62.001)
    with pytest.raises(ProtocolError, match=r"frame 1 is at 60\.501 s, 60001 ms after"):
        Recording(30.0, np.zeros((2, 10), np.uint8), np.ones(2, bool), times=[0.5, 60.501])
    assert MAX_GAP_MS == 60_000


@pytest.mark.parametrize("fps", [0.0001, 0.999, 1000.5, 2000])
def test_frame_rates_outside_1_to_1000_are_refused(fps: float) -> None:
    # was: 0.0001 fps was accepted, and render divided by zero (Fraction(fps)
    # .limit_denominator(1001) is 0) leaving a 0-byte temporary file
    message = f"recording fps is {fps!r}, it must be a number in 1..1000"
    with pytest.raises(ProtocolError, match=re.escape(message)):
        recording_from_bytes(_frames_at(0, fps=fps))
    with pytest.raises(ProtocolError, match=re.escape(message)):
        Recording(fps, np.zeros((1, 10), np.uint8), np.ones(1, bool))
    with pytest.raises(ProtocolError, match=re.escape(message)):
        RecordingEncoder(fps)
    assert (MIN_FPS, MAX_FPS) == (1.0, 1000.0)
    assert recording_from_bytes(_frames_at(0, fps=1.0)).fps == 1.0


def test_extra_record_round_trip_and_golden_file() -> None:
    recording = Recording(
        small().fps, small().codes, small().tracked, {"source": "test"}, small().times,
        extra={"test": b"\x01\x02"},
    )  # fmt: skip
    data = recording_bytes(recording)
    assert data == (DATA / "rec_small_extra.ifp").read_bytes() == doc_block("rec_small_extra.ifp")
    back = read_recording(DATA / "rec_small_extra.ifp")
    assert back.extra == {"test": b"\x01\x02"} and back.metadata == {"source": "test"}
    assert recording_bytes(back) == data  # canonical
    items = RecordingDecoder().feed(data)
    assert [type(i) for i in items][-2:] == [RecordingExtra, RecordingEnd]
    assert recording_bytes(small()) == (DATA / "rec_small.ifp").read_bytes()  # none: as before


def test_extra_record_refusals() -> None:
    body = recording_bytes(small())[:-9]

    def ended(tail: bytes, frames: int = 3) -> bytes:
        data = body + tail
        return data + struct.pack(">BII", 0xFF, frames, zlib.crc32(data))

    def record(payload: bytes) -> bytes:
        return b"\xfe" + struct.pack(">I", len(payload)) + payload

    cases = [
        (b"\xfe" + struct.pack(">I", EXTRA_LIMIT + 1), "field length is 50331649, it must be"),
        (b"\xfe\x00\x00\x00\x00", "field length is 0"),
        (record(msgpack.packb({})), "it must be a non-empty map with str keys"),
        (record(msgpack.packb([1])), "is list [1], it must be a non-empty map"),
        (record(msgpack.packb({1: 2})), "is not valid msgpack"),  # strict_map_key
        (record(b"\xc1"), "is not valid msgpack"),
        (record(msgpack.packb({"a": 1})) * 2, "follows the extra record"),
    ]
    for tail, fragment in cases:
        with pytest.raises(ProtocolError, match=re.escape(fragment)):
            recording_from_bytes(ended(tail))
    decoder = RecordingDecoder()  # an over-long record is refused before it is buffered
    with pytest.raises(ProtocolError, match="field length is 4294967295"):
        decoder.feed(body + b"\xfe\xff\xff\xff\xff")
    with pytest.raises(ProtocolError, match="extra data is"):
        RecordingEncoder(30.0, extra={"x": b"\x00" * (EXTRA_LIMIT + 1)})
    with pytest.raises(ProtocolError, match="extra must be a dict with str keys"):
        Recording(30.0, np.zeros((1, 10), np.uint8), np.ones(1, bool), extra={1: 2})  # type: ignore[dict-item]


def test_write_errors_name_the_final_output(tmp_path: Path) -> None:
    path = tmp_path / "out.ifp"
    big = Recording(30.0, np.zeros((1, 10), np.uint8), np.ones(1, bool), {"x": "y" * 70_000})
    with pytest.raises(ProtocolError) as info:
        write_recording(path, big)
    assert str(info.value).startswith(f"cannot write recording {path}: recording header is ")
    assert str(info.value).endswith("bytes, the limit is 65535")
    assert list(tmp_path.iterdir()) == []
