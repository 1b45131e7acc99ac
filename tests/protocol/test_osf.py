"""OpenSeeFace datagrams: the real packets of liveportrait_d18, strictness, fuzzing, and the
conversion of records to our ten parameters (protocol.parameters_from_osf) against the
reference .npz."""

from __future__ import annotations

import random
import struct
from pathlib import Path

import numpy as np
import pytest

from inkface.protocol import (
    OSF_RECORD_SIZE,
    OsfInput,
    OsfRecord,
    ProtocolError,
    decode_osf,
    encode_osf,
    parameters_from_landmarks,
    parameters_from_osf,
)
from inkface.protocol._osf import OSF_FEATURE_NAMES

FIRST_ROW = 100  # packets_d18.bin holds frames 100-159 of liveportrait_d18.mp4


def read_packets(path: Path) -> list[bytes]:
    """The length-prefixed datagrams of packets_d18.bin (README: 4-byte LE length + bytes)."""
    data = path.read_bytes()
    packets, index = [], 0
    while index < len(data):
        (length,) = struct.unpack_from("<I", data, index)
        packets.append(data[index + 4 : index + 4 + length])
        index += 4 + length
    assert index == len(data)
    return packets


@pytest.fixture(scope="module")
def packets(shared_data: Path) -> list[bytes]:
    return read_packets(shared_data / "reference_osf" / "packets_d18.bin")


@pytest.fixture(scope="module")
def reference(shared_data: Path) -> dict[str, np.ndarray]:
    with np.load(shared_data / "reference_osf" / "liveportrait_d18.npz") as npz:
        return {key: npz[key] for key in npz.files}


def synthetic(face_id: int = 0, **changes: object) -> OsfRecord:
    """A plausible record built by hand (a 640x480 face), with fields overridden."""
    rng = np.random.default_rng(face_id)
    fields: dict[str, object] = {
        "time": 1700000000.25,
        "face_id": face_id,
        "width": 640.0,
        "height": 480.0,
        "eye_open": np.array([1.0, 0.75], np.float32),
        "success": True,
        "pnp_error": 3.5,
        "quaternion": np.array([0.7, 0.7, -0.04, -0.02], np.float32),
        "euler": np.array([-178.0, 5.0, 89.0], np.float32),
        "translation": np.array([-0.2, -0.05, -2.6], np.float32),
        "confidence": rng.uniform(0.4, 1.1, 68).astype(np.float32),
        "landmarks": np.column_stack([rng.uniform(200, 440, 68), rng.uniform(150, 400, 68)]).astype(
            np.float32
        ),
        "points3d": rng.normal(0, 1, (70, 3)).astype(np.float32),
        "features": rng.uniform(-1, 1, 14).astype(np.float32),
    }
    fields.update(changes)
    return OsfRecord(**fields)  # type: ignore[arg-type]


def test_packet_file_is_what_the_readme_says(packets: list[bytes]) -> None:
    assert len(packets) == 60
    assert {len(p) for p in packets} == {OSF_RECORD_SIZE}


def test_first_packet_decodes_to_the_documented_values(packets: list[bytes]) -> None:
    (record,) = decode_osf(packets[0])
    assert record.time == 1797125896.1419692
    assert record.face_id == 0
    assert (record.width, record.height) == (480.0, 480.0)
    assert record.frame_size == (480, 480)
    assert record.eye_open.tolist() == [1.0, 1.0]
    assert record.success is True
    assert record.pnp_error == pytest.approx(4.90797, abs=5e-6)
    np.testing.assert_allclose(
        record.quaternion, [0.711654, 0.700675, -0.043390, -0.026852], atol=5e-7
    )
    np.testing.assert_allclose(record.euler, [-178.69942, 5.703858, 89.17401], atol=5e-5)
    np.testing.assert_allclose(record.translation, [-0.276971, -0.060248, -2.663995], atol=5e-7)
    np.testing.assert_allclose(record.landmarks[0], [125.72678, 228.73566], atol=5e-5)
    np.testing.assert_allclose(record.landmarks[66], [195.31671, 224.85097], atol=5e-5)
    assert record.features[2] == pytest.approx(0.267636, abs=5e-7)
    assert record.feature("eyebrow_steepness_l") == record.features[2]
    assert len(OSF_FEATURE_NAMES) == record.features.shape[0] == 14


def test_every_packet_equals_its_npz_row(
    packets: list[bytes], reference: dict[str, np.ndarray]
) -> None:
    for k, packet in enumerate(packets):
        (record,) = decode_osf(packet)
        row = FIRST_ROW + k
        assert reference["detected"][row]
        assert record.time == reference["time"][row]
        assert int(record.success) == reference["success"][row]
        for field in (
            "landmarks",
            "confidence",
            "features",
            "euler",
            "quaternion",
            "translation",
            "eye_open",
        ):
            np.testing.assert_array_equal(
                getattr(record, field), reference[field][row], err_msg=field
            )
        assert record.pnp_error == reference["pnp_error"][row]
        np.testing.assert_array_equal(
            record.points3d.astype(np.float16), reference["points3d"][row]
        )
        assert record.frame_size == (int(reference["width"]), int(reference["height"]))


def test_encode_is_the_exact_inverse_on_real_packets(packets: list[bytes]) -> None:
    for packet in packets:
        records = decode_osf(packet)
        assert encode_osf(records) == packet
        assert records[0].same_as(decode_osf(packet)[0])


def test_several_faces_per_datagram() -> None:
    faces = [synthetic(0), synthetic(1), synthetic(7)]
    datagram = encode_osf(faces)
    assert len(datagram) == 3 * OSF_RECORD_SIZE
    decoded = decode_osf(datagram)
    assert [r.face_id for r in decoded] == [0, 1, 7]
    assert all(a.same_as(b) for a, b in zip(faces, decoded, strict=True))
    assert encode_osf(decoded) == datagram


def test_decoded_arrays_are_read_only(packets: list[bytes]) -> None:
    (record,) = decode_osf(packets[0])
    with pytest.raises(ValueError):
        record.landmarks[0, 0] = 0.0


@pytest.mark.parametrize(
    "length", [0, 1, 4, OSF_RECORD_SIZE - 1, OSF_RECORD_SIZE + 1, 2 * OSF_RECORD_SIZE - 3]
)
def test_wrong_length_names_length_and_record_size(length: int) -> None:
    with pytest.raises(ProtocolError, match=rf"{length} bytes.*multiple of {OSF_RECORD_SIZE}"):
        decode_osf(bytes(length))


def test_longer_than_a_udp_datagram_is_refused() -> None:
    data = encode_osf([synthetic()]) * 37
    with pytest.raises(ProtocolError, match="largest UDP datagram"):
        decode_osf(data)


def _patch(datagram: bytes, offset: int, fmt: str, value: object) -> bytes:
    data = bytearray(datagram)
    struct.pack_into(fmt, data, offset, value)
    return bytes(data)


LANDMARKS = 345
BAD_FIELDS = [
    ("time NaN", 0, "<d", float("nan"), r"time is nan"),
    ("time negative", 0, "<d", -1.0, r"time is -1.0, must be finite and >= 0"),
    ("width zero", 12, "<f", 0.0, r"frame width is 0.0 px, must be a whole number in 1\.\.16384"),
    ("width absurd", 12, "<f", 1e9, r"frame width is 1000000000.0 px"),
    ("height fractional", 16, "<f", 480.5, r"frame height is 480.5 px"),
    ("height inf", 16, "<f", float("inf"), r"frame height is inf px"),
    (
        "eye open above 1",
        24,
        "<f",
        1.5,
        r"eye_open\[1\] is 1.5, must be finite and within \[0, 1\]",
    ),
    ("success 2", 28, "<B", 2, r"success is 2, must be 0 or 1"),
    ("pnp error negative", 29, "<f", -2.0, r"pnp_error is -2.0"),
    ("quaternion NaN", 33 + 8, "<f", float("nan"), r"quaternion\[2\] is nan"),
    ("euler inf", 49, "<f", float("-inf"), r"euler\[0\] is -inf"),
    ("translation NaN", 61 + 4, "<f", float("nan"), r"translation\[1\] is nan"),
    ("confidence NaN", 73 + 4 * 10, "<f", float("nan"), r"confidence\[10\] is nan"),
    ("landmark x NaN", LANDMARKS + 8 * 30, "<f", float("nan"), r"landmarks\[30\]\.x is nan px"),
    ("landmark y inf", LANDMARKS + 8 * 66 + 4, "<f", float("inf"), r"landmarks\[66\]\.y is inf px"),
    (
        "landmark far off",
        LANDMARKS + 8 * 5,
        "<f",
        5000.0,
        r"landmarks\[5\]\.x is 5000.0 px.*\[-480, 960\]",
    ),
    ("points3d NaN", 889 + 4 * 7, "<f", float("nan"), r"points3d\[7\] is nan"),
    ("feature inf", 1729 + 4 * 13, "<f", float("inf"), r"features\[13\] is inf"),
]


@pytest.mark.parametrize(
    ("what", "offset", "fmt", "value", "message"), BAD_FIELDS, ids=[b[0] for b in BAD_FIELDS]
)
def test_bad_field_names_field_value_and_limit(
    packets: list[bytes], what: str, offset: int, fmt: str, value: object, message: str
) -> None:
    with pytest.raises(ProtocolError, match=message):
        decode_osf(_patch(packets[0], offset, fmt, value))


def test_bad_second_record_names_the_record(packets: list[bytes]) -> None:
    bad = _patch(packets[1], LANDMARKS, "<f", float("nan"))
    with pytest.raises(ProtocolError, match=r"record 1: landmarks\[0\]\.x is nan"):
        decode_osf(packets[0] + bad)


def test_landmarks_may_stray_a_little_off_the_frame(packets: list[bytes]) -> None:
    decode_osf(_patch(packets[0], LANDMARKS, "<f", -30.0))
    decode_osf(_patch(packets[0], LANDMARKS + 4, "<f", 500.0))


def test_encoder_refuses_what_the_decoder_refuses() -> None:
    with pytest.raises(ProtocolError, match="at least one face"):
        encode_osf([])
    with pytest.raises(ProtocolError, match="frame width is 0.0"):
        encode_osf([synthetic(width=0.0)])
    with pytest.raises(ProtocolError, match=r"landmarks has shape \(66, 2\)"):
        encode_osf([synthetic(landmarks=np.zeros((66, 2), np.float32))])
    with pytest.raises(ProtocolError, match="face_id is 4294967296"):
        encode_osf([synthetic(face_id=2**32)])


def test_fuzzed_packets_decode_or_raise_protocol_error(packets: list[bytes]) -> None:
    """Mutated real packets: each one decodes (and re-encodes to itself) or is a ProtocolError."""
    rng = random.Random(1785)
    accepted = refused = 0
    for trial in range(4000):
        data = bytearray(rng.choice(packets))
        kind = trial % 4
        if kind == 0:  # flip bits
            for _ in range(rng.randint(1, 8)):
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        elif kind == 1:  # overwrite a float with something nasty
            offset = rng.randrange(0, len(data) - 4)
            value = rng.choice([float("nan"), float("inf"), -1e30, 1e30, -0.0, 0.0, 65536.0])
            struct.pack_into("<f", data, offset, value)
        elif kind == 2:  # truncate or extend
            data = (
                data[: rng.randrange(len(data))]
                if rng.random() < 0.5
                else data + bytes(rng.randint(1, 9))
            )
        else:  # random bytes of a valid length
            data = bytearray(rng.randbytes(OSF_RECORD_SIZE * rng.randint(1, 2)))
        try:
            records = decode_osf(bytes(data))
        except ProtocolError:
            refused += 1
            continue
        accepted += 1
        assert encode_osf(records) == bytes(data)
    assert accepted > 500 and refused > 500


# --- records to parameters (protocol.parameters_from_osf) ------------------------------


def test_converted_parameters_equal_the_geometry_on_the_npz_landmarks(
    packets: list[bytes], reference: dict[str, np.ndarray]
) -> None:
    source = OsfInput()
    size = (int(reference["width"]), int(reference["height"]))
    for k, packet in enumerate(packets):
        (params,) = source.feed(packet)
        expected = parameters_from_landmarks(
            reference["landmarks"][FIRST_ROW + k], size, scheme="osf"
        )
        np.testing.assert_array_equal(params, expected)
        assert np.isfinite(params).all()
        assert source.last_record is not None and source.last_record.frame_size == size
    assert source.counters() == {
        "datagrams": 60,
        "records": 60,
        "frames": 60,
        "malformed": 0,
        "other_faces": 0,
        "untracked": 0,
    }


def test_parameters_are_plausible_for_a_frontal_face(packets: list[bytes]) -> None:
    """d18 is a frontal, upright face near the frame centre: values near the neutral ones."""
    source = OsfInput()
    values = np.array([source.feed(p)[0] for p in packets])
    assert np.all(np.abs(values[:, 0] - 0.5) < 0.1) and np.all(np.abs(values[:, 2]) < 0.2)
    assert np.all((values[:, 3:5] > 0.05) & (values[:, 3:5] < 0.2))  # eyelids, IPD
    assert np.all((values[:, 7] > 0.5) & (values[:, 7] < 1.2))  # mouth width, IPD


def test_malformed_datagrams_are_counted_and_dropped(packets: list[bytes]) -> None:
    source = OsfInput()
    assert source.feed(b"\x00" * 17) == []
    assert source.feed(packets[0][:-1]) == []
    assert len(source.feed(packets[0])) == 1
    assert source.malformed == 2 and source.frames == 1
    assert source.last_error is not None and "1784 bytes" in source.last_error


def test_face_selection() -> None:
    both = encode_osf([synthetic(3), synthetic(5)])
    follow_first = OsfInput()
    (p,) = follow_first.feed(both)
    np.testing.assert_array_equal(p, parameters_from_osf(synthetic(3)))
    assert follow_first.other_faces == 1
    # The followed face vanishes and another appears: follow the new one.
    (p,) = follow_first.feed(encode_osf([synthetic(9)]))
    np.testing.assert_array_equal(p, parameters_from_osf(synthetic(9)))

    only_five = OsfInput(face_id=5)
    (p,) = only_five.feed(both)
    np.testing.assert_array_equal(p, parameters_from_osf(synthetic(5)))
    assert only_five.feed(encode_osf([synthetic(3)])) == []
    assert only_five.other_faces == 2


def test_coincident_pupils_are_untracked() -> None:
    landmarks = synthetic().landmarks.copy()
    landmarks[67] = landmarks[66]
    source = OsfInput()
    assert source.feed(encode_osf([synthetic(landmarks=landmarks)])) == []
    assert source.untracked == 1
