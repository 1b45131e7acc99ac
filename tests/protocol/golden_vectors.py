"""The golden test vectors of docs/protocol.md, built from explicit field values.

``python tests/protocol/golden_vectors.py`` (re)writes tests/data/protocol/*.bin and prints the
markdown tables that docs/protocol.md carries; test_vectors.py checks that the doc, the
.bin files and the codec agree. Valid and invalid vectors sit side by side
(``key_neutral.bin`` next to ``key_neutral_invalid_padding.bin``).
"""

from __future__ import annotations

import struct
import sys
import zlib
from pathlib import Path

import msgpack

from inkface.protocol import (
    NEUTRAL,
    Datagram,
    DeltaFrame,
    HeldFrame,
    KeyFrame,
    RepeatFrame,
    StreamInfo,
    encode_datagram,
    quantise,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "protocol"

NEUTRAL_CODES = tuple(
    int(c) for c in quantise(NEUTRAL)
)  # (128, 115, 128, 88, 88, 89, 89, 131, 128, 88)
MOVED = (
    129,
    115,
    127,
    88,
    88,
    91,
    91,
    131,
    125,
    93,
)  # NEUTRAL_CODES + (1, 0, -1, 0, 0, 2, 2, 0, -3, 5)

DATAGRAMS: dict[str, Datagram] = {
    # key datagram: stream 42, 30.00 fps, clock 0, sent at 1000 ms; one tracked neutral frame
    "key_neutral": Datagram(
        seq=0,
        frames=(KeyFrame(tracked=True, codes=NEUTRAL_CODES),),
        stream=StreamInfo(stream_id=42, fps_centi=3000, clock=0, timestamp_ms=1000),
    ),
    # the next datagram: one tracked frame as deltas from the previous one (shift 0), its
    # refresh slot (seq 1: parameter 1, pupil_y) holding the absolute code 115
    "delta_small": Datagram(
        seq=1,
        frames=(DeltaFrame(shift=0, deltas=(1, 0, -1, 0, 0, 2, 2, 0, -3, 5), refresh=115),),
    ),
    # then one frame without a face
    "held": Datagram(seq=2, frames=(HeldFrame(),)),
    # three frames in one key datagram: untracked key frame, a delta, a held frame
    "key_three_frames": Datagram(
        seq=3,
        frames=(
            KeyFrame(tracked=False, codes=MOVED),
            DeltaFrame(shift=0, deltas=(0, 0, 1, -1, 0, 0, 0, 0, 0, 0)),
            HeldFrame(),
        ),
        stream=StreamInfo(stream_id=42, fps_centi=3000, clock=3, timestamp_ms=1100),
    ),
    # a jump of +100 codes in mouth_width (k = 1) and -128 in lip_lower (k = 2) at shift 0:
    # escapes (8 ones + the raw 8-bit value); the refresh slot (seq 4) holds eyelid_right
    "delta_escape": Datagram(
        seq=4,
        frames=(DeltaFrame(shift=0, deltas=(0, 0, 0, 0, 0, 0, 0, 100, 0, -128), refresh=88),),
    ),
    # a key datagram with the auth flag and a 4-byte tag (the codec carries it, unchecked)
    "key_auth": Datagram(
        seq=5,
        frames=(KeyFrame(tracked=True, codes=NEUTRAL_CODES),),
        stream=StreamInfo(stream_id=7, fps_centi=1000, clock=0x123456, timestamp_ms=0xBEEF),
        auth_tag=bytes.fromhex("deadbeef"),
    ),
    # a repeat frame (tracked, unchanged: 2 bits), then a delta frame carrying the refresh
    # slot (seq 6: parameter 6, brow_right), then a frame without a face
    "delta_repeat": Datagram(
        seq=6,
        frames=(
            RepeatFrame(),
            DeltaFrame(shift=1, deltas=(0, 0, 0, 3, 3, 0, 0, 0, 0, 0), refresh=91),
            HeldFrame(),
        ),
    ),
    # every field at its maximum: 8 frames, seq 127, clock 2**24-1, 655.35 fps
    "key_limits": Datagram(
        seq=127,
        frames=(KeyFrame(tracked=True, codes=(255,) * 10),)
        + (DeltaFrame(shift=3, deltas=(127, -128, 0, 0, 0, 0, 0, 0, 0, 1)),)
        + (HeldFrame(),) * 6,
        stream=StreamInfo(stream_id=255, fps_centi=0xFFFF, clock=0xFFFFFF, timestamp_ms=0xFFFF),
    ),
}


def _flip_padding(data: bytes) -> bytes:
    return data[:-1] + bytes([data[-1] | 1])


def invalid_datagrams() -> dict[str, tuple[bytes, str]]:
    """name -> (bytes, a fragment of the ProtocolError message)."""
    key = encode_datagram(DATAGRAMS["key_neutral"])
    delta = encode_datagram(DATAGRAMS["delta_small"])
    esc = encode_datagram(DATAGRAMS["delta_escape"])
    return {
        "empty_invalid": (b"", "datagram is 0 bytes"),
        "one_byte_invalid": (b"\x40", "datagram is 1 bytes"),
        "key_neutral_invalid_version0": (bytes([key[0] & 0x3F]) + key[1:], "field version is 0"),
        "key_neutral_invalid_version2": (
            bytes([key[0] & 0x3F | 0x80]) + key[1:],
            "field version is 2",
        ),
        "key_neutral_invalid_kind2": (bytes([key[0] & 0xCF | 0x20]) + key[1:], "field kind is 2"),
        "key_neutral_invalid_kind_fap": (
            bytes([key[0] & 0xCF | 0x10]) + key[1:],
            "field kind is 1",
        ),
        "key_neutral_invalid_short": (key[:9], "a key datagram needs at least 11"),
        "key_neutral_invalid_padding": (_flip_padding(key), "padding bits are 0b0000001"),
        "key_neutral_invalid_trailing": (key + b"\x00", "1 trailing byte(s)"),
        "key_neutral_invalid_fps0": (key[:3] + b"\x00\x00" + key[5:], "field fps_centi is 0"),
        "key_neutral_invalid_noauth_room": (
            bytes([key[0] | 0x08]) + key[1:13],
            "with an auth tag needs",
        ),
        "delta_small_invalid_count8": (
            bytes([delta[0] | 0x03, delta[1] | 0x80]) + delta[2:],
            "ends inside field frame",
        ),
        # delta 0 of parameter 0 (k = 0) coded with the escape: 8 ones then 0x00 (canonical
        # form is the single bit 0)
        "delta_escape_invalid_noncanonical": (
            b"\x40\x04\xcf\xf0\x00",
            "must be coded without escape",
        ),
        "delta_escape_invalid_cut": (esc[:-2], "ends inside field frame 0 delta"),
    }


def _frame(tag: int, codes: tuple[int, ...], ms: int) -> bytes:
    return struct.pack(">B10sI", tag, bytes(codes), ms)


def recordings() -> dict[str, tuple[bytes, str]]:
    """name -> (bytes, "" if valid, "truncated" if truncated, else a fragment of the error)."""
    header = msgpack.packb(
        {"fps": 30.0, "units": "inkface-params-1", "metadata": {"source": "test"}}
    )
    head = b"\x89IFP\r\n\x1a\n" + struct.pack(">BH", 1, len(header)) + header
    frames = _frame(1, NEUTRAL_CODES, 0) + _frame(1, MOVED, 33) + _frame(0, MOVED, 67)
    body = head + frames
    good = body + struct.pack(">BII", 0xFF, 3, zlib.crc32(body))
    extra_map = msgpack.packb({"test": b"\x01\x02"}, use_bin_type=True)
    extra = b"\xfe" + struct.pack(">I", len(extra_map)) + extra_map  # the extra record
    with_extra = body + extra
    gap = head + _frame(1, NEUTRAL_CODES, 0) + _frame(1, MOVED, 0xFFFFFFFF)
    slow_header = msgpack.packb(
        {"fps": 0.0001, "units": "inkface-params-1", "metadata": {"source": "test"}}
    )
    slow = b"\x89IFP\r\n\x1a\n" + struct.pack(">BH", 1, len(slow_header)) + slow_header
    extra_frame = head + frames[:30] + extra + frames[30:]
    return {
        "rec_small_extra.ifp": (
            with_extra + struct.pack(">BII", 0xFF, 3, zlib.crc32(with_extra)),
            "",
        ),
        "rec_small_invalid_gap.ifp": (
            gap + struct.pack(">BII", 0xFF, 2, zlib.crc32(gap)),
            "frame 1 field time_ms is 4294967295, 4294967295 ms after the previous frame; "
            "the longest gap is 60000 ms",
        ),
        "rec_small_invalid_fps.ifp": (
            slow + frames + struct.pack(">BII", 0xFF, 3, zlib.crc32(slow + frames)),
            "recording fps is 0.0001, it must be a number in 1..1000",
        ),
        "rec_small_invalid_extra_frame.ifp": (
            extra_frame + struct.pack(">BII", 0xFF, 3, zlib.crc32(extra_frame)),
            "follows the extra record",
        ),
        "rec_small.ifp": (good, ""),
        "rec_small_truncated.ifp": (body[:-8], "truncated"),
        "rec_small_invalid_crc.ifp": (good[:-1] + bytes([good[-1] ^ 1]), "field crc32"),
        "rec_small_invalid_count.ifp": (
            body + struct.pack(">BII", 0xFF, 2, zlib.crc32(body)),
            "field frame_count is 2",
        ),
        "rec_small_invalid_tag.ifp": (head + b"\x02" + frames[1:], "record tag at offset"),
        "rec_small_invalid_trailing.ifp": (good + b"\x00", "after its end record"),
        "rec_small_invalid_version.ifp": (
            head[:8] + b"\x02" + head[9:] + frames,
            "field version is 2",
        ),
        "rec_small_invalid_time.ifp": (
            head + _frame(1, NEUTRAL_CODES, 40) + _frame(1, MOVED, 39),
            "field time_ms is 39",
        ),
        "rec_not_ifp_invalid.ifp": (b"RIFF\x24\x00\x00\x00WAVEfmt ", "not an .ifp recording"),
    }


def datagram_files() -> dict[str, bytes]:
    files = {f"{name}.bin": encode_datagram(d) for name, d in DATAGRAMS.items()}
    files.update({f"{name}.bin": data for name, (data, _) in invalid_datagrams().items()})
    return files


def _hex(data: bytes) -> str:
    return data.hex(" ")


def markdown() -> str:
    lines = ["| vector | bytes (hex) |", "| --- | --- |"]
    lines += [f"| `{name}` | `{_hex(encode_datagram(d))}` |" for name, d in DATAGRAMS.items()]
    lines += ["", "| invalid vector | bytes (hex) | error names |", "| --- | --- | --- |"]
    for name, (data, fragment) in invalid_datagrams().items():
        lines.append(f"| `{name}` | `{_hex(data) or '(empty)'}` | {fragment} |")
    lines += ["", "| file | bytes (hex) | result |", "| --- | --- | --- |"]
    for name, (data, fragment) in recordings().items():
        lines.append(f"| `{name}` | `{_hex(data)}` | {fragment or 'valid'} |")
    return "\n".join(lines)


def main() -> int:
    DATA.mkdir(parents=True, exist_ok=True)
    for name, data in datagram_files().items():
        (DATA / name).write_bytes(data)
    for name, (data, _) in recordings().items():
        (DATA / name).write_bytes(data)
    print(markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
