"""VMC blendshapes: the mapping both ways, bundle limits, strict parsing, fuzzing."""

from __future__ import annotations

import math
import random
import struct
import threading

import numpy as np
import pytest
from pythonosc import osc_bundle, osc_bundle_builder, osc_message, osc_message_builder

from inkface.protocol import (
    NEUTRAL,
    PARAMETERS,
    ProtocolError,
    VmcInput,
    VmcReceiver,
    parse_vmc,
    vmc_bundles,
)
from inkface.protocol._vmc import (
    ARKIT_BLENDSHAPES,
    FULL_SCALE,
    VMC_ADDRESS_APPLY,
    VMC_ADDRESS_BLEND,
    blendshapes_from_parameters,
    canonical_blendshape,
    parameters_from_blendshapes,
)

F32 = 2e-7  # relative precision of an OSC float

LOW = np.array([p.low for p in PARAMETERS])
HIGH = np.array([p.high for p in PARAMETERS])


def representable(rng: np.random.Generator) -> np.ndarray:
    """Random parameters inside what the blendshapes can carry without saturating."""
    p = NEUTRAL.copy()
    p[2] = rng.uniform(-0.7, 0.7)
    p[3:5] = rng.uniform(0.005, FULL_SCALE["eye_wide"] - 0.005, 2)
    p[5:7] = rng.uniform(FULL_SCALE["brow_down"] + 0.005, FULL_SCALE["brow_up"] - 0.005, 2)
    p[7] = NEUTRAL[7] + rng.uniform(-0.29, 0.29)
    opening = rng.uniform(-0.07, 0.54)
    curve = rng.uniform(-0.07, 0.11)
    p[8] = NEUTRAL[8] + opening / 2 - curve
    p[9] = NEUTRAL[9] + opening / 2 + curve
    return p


def receive(datagrams: list[bytes], receiver: VmcReceiver | None = None) -> list[np.ndarray]:
    receiver = receiver or VmcReceiver()
    frames: list[np.ndarray] = []
    for datagram in datagrams:
        frames.extend(receiver.feed(datagram))
    return frames


def message(address: str, *args: object, types: str | None = None) -> osc_message.OscMessage:
    builder = osc_message_builder.OscMessageBuilder(address=address)
    for i, arg in enumerate(args):
        builder.add_arg(arg, types[i] if types else None)  # type: ignore[arg-type]
    return builder.build()


def bundle(*contents: osc_message.OscMessage | osc_bundle.OscBundle) -> bytes:
    builder = osc_bundle_builder.OscBundleBuilder(osc_bundle_builder.IMMEDIATELY)
    for content in contents:
        builder.add_content(content)
    return builder.build().dgram


# --- out -------------------------------------------------------------------------------------


def test_bundles_stay_under_1200_bytes_and_end_with_apply() -> None:
    for head in (False, True):
        for emotions in (False, True):
            datagrams = vmc_bundles(NEUTRAL, head=head, emotions=emotions)
            assert len(datagrams) >= 2
            assert all(len(d) <= 1200 for d in datagrams)
            messages = [m for d in datagrams for m in osc_bundle.OscBundle(d)]
            assert [m.address for m in messages].count(VMC_ADDRESS_APPLY) == 1
            assert messages[-1].address == VMC_ADDRESS_APPLY
            names = [m.params[0] for m in messages if m.address == VMC_ADDRESS_BLEND]
            assert set(ARKIT_BLENDSHAPES) <= set(names)
            assert {"A", "I", "U", "E", "O", "Blink_L", "Blink_R"} <= set(names)
            assert ({"Joy", "Sorrow", "Angry"} <= set(names)) == emotions
            assert len(names) == len(set(names))


def test_smaller_bundle_limit_and_name_sets() -> None:
    small = vmc_bundles(NEUTRAL, max_bytes=300)
    assert len(small) > 6 and all(len(d) <= 300 for d in small)
    vrm_only = vmc_bundles(NEUTRAL, shapes=["vrm"])
    assert len(vrm_only) == 1
    names = {m.params[0] for m in osc_bundle.OscBundle(vrm_only[0]) if m.params}
    assert names == {"A", "I", "U", "E", "O", "Blink_L", "Blink_R"}
    with pytest.raises(ProtocolError, match="unknown blendshape set"):
        vmc_bundles(NEUTRAL, shapes=["live2d"])
    with pytest.raises(ProtocolError, match="too long"):
        vmc_bundles(NEUTRAL, max_bytes=40)


def test_neutral_face_is_all_zero_weights() -> None:
    weights = blendshapes_from_parameters(NEUTRAL, emotions=True)
    assert max(weights.values()) == pytest.approx(0.0, abs=1e-12)


def test_documented_examples() -> None:
    p = NEUTRAL.copy()
    p[3] = 0.0  # left eye shut
    p[4] = 0.055  # right eye half shut
    p[9] = NEUTRAL[9] + FULL_SCALE["mouth_open"]  # the jaw drops the lower lip
    p[8] = NEUTRAL[8]
    w = blendshapes_from_parameters(p)
    assert w["Blink_L"] == w["eyeBlinkLeft"] == 1.0
    assert w["Blink_R"] == pytest.approx(0.5)
    # Opening o = 0.55 (jawOpen 1) and curve c = 0.275 (saturated smile).
    assert w["jawOpen"] == 1.0 and w["mouthSmileLeft"] == 1.0
    assert w["A"] == 1.0 and w["O"] == w["U"] == w["I"] == w["E"] == 0.0


def test_nan_and_bad_shapes_are_refused() -> None:
    with pytest.raises(ProtocolError, match="NaN"):
        vmc_bundles(np.full(10, np.nan))
    with pytest.raises(ProtocolError, match="shape"):
        vmc_bundles(np.zeros(9))


# --- round trips --------------------------------------------------------------------------


def test_round_trip_recovers_every_representable_parameter() -> None:
    rng = np.random.default_rng(39539)
    for _ in range(300):
        p = representable(rng)
        (back,) = receive(vmc_bundles(p, head=True))
        np.testing.assert_allclose(back, p, rtol=0, atol=2e-6)


def test_without_head_the_pose_is_neutral() -> None:
    rng = np.random.default_rng(1)
    p = representable(rng)
    p[0], p[1] = 0.3, 0.7
    (back,) = receive(vmc_bundles(p))
    np.testing.assert_array_equal(back[0:3], NEUTRAL[0:3])  # pupil position and roll are lost
    np.testing.assert_allclose(back[3:], p[3:], atol=2e-6)


def test_arkit_only_and_vrm_only_senders() -> None:
    rng = np.random.default_rng(2)
    p = representable(rng)
    (arkit,) = receive(vmc_bundles(p, shapes=["arkit"]))
    np.testing.assert_allclose(arkit[3:], p[3:], atol=2e-6)
    # VRM presets carry the blink (not wide eyes), width and opening (not brows or smile).
    q = p.copy()
    q[3:5] = [0.02, 0.09]
    (vrm,) = receive(vmc_bundles(q, shapes=["vrm"]))
    np.testing.assert_allclose(vrm[3:5], q[3:5], atol=2e-6)
    np.testing.assert_allclose(vrm[5:7], NEUTRAL[5:7])
    np.testing.assert_allclose(vrm[7], q[7], atol=2e-6)
    np.testing.assert_allclose(vrm[8] + vrm[9], q[8] + q[9], atol=2e-6)


def test_values_saturate_outside_the_blendshape_range() -> None:
    p = HIGH.copy()
    (back,) = receive(vmc_bundles(p, head=True))
    assert np.all(back <= HIGH + 1e-9) and np.all(back >= LOW - 1e-9)
    assert back[3] == pytest.approx(FULL_SCALE["eye_wide"])
    assert back[5] == pytest.approx(FULL_SCALE["brow_up"])


# --- in: names, presets, head -------------------------------------------------------------


def test_names_match_case_and_underscore_insensitively_with_vrm1_aliases() -> None:
    assert canonical_blendshape("eyeBlinkLeft") == "eyeBlinkLeft"
    assert canonical_blendshape("EyeBlinkLeft") == "eyeBlinkLeft"  # VMagicMirror perfect sync
    assert canonical_blendshape("eyeblink_l") == "eyeBlinkLeft"
    assert canonical_blendshape("JAWOPEN") == "jawOpen"
    assert canonical_blendshape("blink_l") == "Blink_L"
    assert canonical_blendshape("blinkLeft") == "Blink_L"
    assert canonical_blendshape("aa") == "A"
    assert canonical_blendshape("happy") == "Joy"
    assert canonical_blendshape("surprised") == "Surprised"
    assert canonical_blendshape("tail_wag") is None


def test_vrm_presets_from_a_vrm_only_tracker() -> None:
    r = VmcReceiver()
    datagram = bundle(
        message(VMC_ADDRESS_BLEND, "blink", 1.0),
        message(VMC_ADDRESS_BLEND, "aa", 1.0),
        message(VMC_ADDRESS_BLEND, "happy", 1.0),
        message(VMC_ADDRESS_BLEND, "angry", 1.0),
        message(VMC_ADDRESS_APPLY),
    )
    (p,) = r.feed(datagram)
    assert p[3] == p[4] == 0.0  # Blink closes both eyes
    assert p[5] == p[6] == pytest.approx(FULL_SCALE["brow_down"])  # Angry lowers the brows
    opening = p[8] + p[9] - NEUTRAL[8] - NEUTRAL[9]
    curve = (p[9] - p[8]) / 2 - (NEUTRAL[9] - NEUTRAL[8]) / 2
    assert opening == pytest.approx(FULL_SCALE["mouth_open"])
    assert curve == pytest.approx(FULL_SCALE["smile"] - 0.5 * FULL_SCALE["frown"])


def test_arkit_names_win_over_vrm_presets() -> None:
    p = parameters_from_blendshapes({"Blink_L": 1.0, "eyeBlinkLeft": 0.0, "eyeBlinkRight": 0.0})
    assert p[3] == pytest.approx(NEUTRAL[3])


def test_arkit_extras_on_input() -> None:
    p = parameters_from_blendshapes(
        {"jawOpen": 1.0, "mouthClose": 1.0, "mouthUpperUpLeft": 1.0, "mouthUpperUpRight": 1.0}
    )
    assert p[8] == pytest.approx(
        NEUTRAL[8] + FULL_SCALE["upper_up"]
    )  # lips closed over an open jaw
    assert p[9] == pytest.approx(NEUTRAL[9])
    p = parameters_from_blendshapes({"browInnerUp": 1.0, "eyeSquintLeft": 1.0})
    assert p[5] == p[6] == pytest.approx(FULL_SCALE["brow_up"])
    assert p[3] == pytest.approx(NEUTRAL[3] - FULL_SCALE["eye_squint"])


def test_head_bone_roll_sign() -> None:
    """Unity +z roll turns the avatar clockwise for a viewer facing it: our angle is negative."""
    half = math.radians(10) / 2
    datagram = bundle(
        message(
            "/VMC/Ext/Bone/Pos", "Head", 0.0, 0.1, 0.0, 0.0, 0.0, math.sin(half), math.cos(half)
        ),
        message(VMC_ADDRESS_APPLY),
    )
    (p,) = VmcReceiver().feed(datagram)
    assert p[2] == pytest.approx(-math.radians(10), abs=1e-6)


def test_values_persist_until_overwritten_and_reset_forgets() -> None:
    r = VmcReceiver()
    (p,) = r.feed(
        bundle(message(VMC_ADDRESS_BLEND, "eyeBlinkLeft", 1.0), message(VMC_ADDRESS_APPLY))
    )
    (q,) = r.feed(message(VMC_ADDRESS_APPLY).dgram)
    np.testing.assert_array_equal(p, q)
    assert q[3] == 0.0
    r.reset()
    np.testing.assert_array_equal(r.parameters(), NEUTRAL)


def test_single_messages_and_nested_bundles() -> None:
    r = VmcReceiver()
    assert r.feed(message(VMC_ADDRESS_BLEND, "jawOpen", 0.5).dgram) == []
    inner = osc_bundle.OscBundle(bundle(message(VMC_ADDRESS_BLEND, "mouthSmileLeft", 1.0)))
    (p,) = r.feed(bundle(inner, message(VMC_ADDRESS_APPLY)))
    assert p[9] + p[8] == pytest.approx(NEUTRAL[8] + NEUTRAL[9] + 0.5 * FULL_SCALE["mouth_open"])
    assert r.counters()["frames"] == 1 and r.malformed == 0


def test_unknown_names_and_addresses_are_counted_not_malformed() -> None:
    r = VmcReceiver()
    datagram = bundle(
        message("/VMC/Ext/OK", 1),
        message("/VMC/Ext/T", 12.5),
        message("/VMC/Ext/Root/Pos", "root", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        message("/VMC/Ext/Bone/Pos", "Hips", 0.0, 0.9, 0.0, 0.0, 0.0, 0.0, 1.0),
        message(VMC_ADDRESS_BLEND, "tail_wag", 1.0),
        message(VMC_ADDRESS_APPLY),
    )
    assert len(r.feed(datagram)) == 1
    assert r.ignored == 4 and r.unknown_names == 1 and r.malformed == 0


def test_integer_values_and_out_of_range_weights() -> None:
    r = VmcReceiver()
    (p,) = r.feed(bundle(message(VMC_ADDRESS_BLEND, "eyeBlinkLeft", 3), message(VMC_ADDRESS_APPLY)))
    assert p[3] == 0.0  # 3 clipped to 1
    (p,) = r.feed(
        bundle(message(VMC_ADDRESS_BLEND, "eyeBlinkLeft", -2.0), message(VMC_ADDRESS_APPLY))
    )
    assert p[3] == pytest.approx(NEUTRAL[3])
    assert r.malformed == 0


# --- malformed input -----------------------------------------------------------------------

MALFORMED_MESSAGES = [
    message(VMC_ADDRESS_BLEND, "jawOpen"),
    message(VMC_ADDRESS_BLEND, 0.5, "jawOpen"),
    message(VMC_ADDRESS_BLEND, "jawOpen", "wide"),
    message(VMC_ADDRESS_BLEND, "jawOpen", True),
    message(VMC_ADDRESS_BLEND, "jawOpen", float("nan")),
    message(VMC_ADDRESS_BLEND, "jawOpen", float("inf")),
    message(VMC_ADDRESS_BLEND, "jawOpen", 0.5, 0.5),
    message(VMC_ADDRESS_BLEND, "jawOpen", b"\x01", types="sb"),
    message("/VMC/Ext/Bone/Pos", "Head", 0.0, 0.0, 0.0),
    message("/VMC/Ext/Bone/Pos", "Head", 0.0, 0.0, 0.0, 0.0, 0.0, float("nan"), 1.0),
]


@pytest.mark.parametrize("bad", MALFORMED_MESSAGES, ids=lambda m: str(m)[:60])
def test_malformed_message_is_dropped_alone(bad: osc_message.OscMessage) -> None:
    r = VmcReceiver()
    good = message(VMC_ADDRESS_BLEND, "eyeBlinkLeft", 1.0)
    (p,) = r.feed(bundle(bad, good, message(VMC_ADDRESS_APPLY)))
    assert p[3] == 0.0  # the good message still counted
    assert r.malformed == 1 and r.last_error
    assert "jawOpen" not in r.values


def _raw_bundle(*elements: bytes) -> bytes:
    return (
        b"#bundle\x00"
        + struct.pack(">Q", 1)
        + b"".join(struct.pack(">i", len(e)) + e for e in elements)
    )


APPLY = message(VMC_ADDRESS_APPLY).dgram
MALFORMED_DATAGRAMS = {
    "empty": b"",
    "junk": b"hello world!",
    "message not aligned": b"/VMC/Ext/Blend/Apply\x00\x00\x00",
    "truncated bundle": b"#bundle\x00\x00\x00",
    "negative element size": b"#bundle\x00" + struct.pack(">Q", 1) + struct.pack(">i", -4),
    "element size past the end": b"#bundle\x00"
    + struct.pack(">Q", 1)
    + struct.pack(">i", 64)
    + APPLY,
    "unaligned element size": b"#bundle\x00"
    + struct.pack(">Q", 1)
    + struct.pack(">i", 3)
    + b"/ab\x00",
    "zero element size": b"#bundle\x00" + struct.pack(">Q", 1) + struct.pack(">i", 0),
    "element of neither kind": _raw_bundle(b"XXXX" + APPLY),
    "too deep": _raw_bundle(_raw_bundle(_raw_bundle(_raw_bundle(_raw_bundle(APPLY))))),
    "bad utf-8 address": b"/VMC\xff\xfe\x00\x00",
    "unterminated string": b"/VMC/Ext/Blend/Val\x00\x00,sf\x00eyeB",
    "unknown type tag": b"/VMC/Ext/Blend/Val\x00\x00,x\x00\x00",
    "tag without comma": b"/VMC/Ext/Blend/Val\x00\x00sf\x00\x00",
    "missing argument bytes": b"/VMC/Ext/Blend/Val\x00\x00,sf\x00jaw\x00",
}


@pytest.mark.parametrize("datagram", MALFORMED_DATAGRAMS.values(), ids=MALFORMED_DATAGRAMS.keys())
def test_malformed_datagram_is_refused_strictly_and_dropped_by_the_receiver(
    datagram: bytes,
) -> None:
    result: list[object] = []

    def work() -> None:  # python-osc alone loops forever on a negative element size
        with pytest.raises(ProtocolError) as info:
            parse_vmc(datagram)
        r = VmcReceiver()
        result.append((r.feed(datagram), r.malformed, str(info.value)))

    thread = threading.Thread(target=work, daemon=True)
    thread.start()
    thread.join(5.0)
    assert result, "parsing did not finish"
    frames, malformed, text = result[0]  # type: ignore[misc]
    assert frames == [] and malformed == 1 and text


def test_fuzzed_datagrams_never_escape_the_receiver() -> None:
    """Mutated real bundles: parse_vmc raises only ProtocolError, feed() never raises."""
    rng = random.Random(1200)
    seeds = vmc_bundles(representable(np.random.default_rng(3)), head=True, emotions=True)
    seeds.append(APPLY)
    r = VmcReceiver()
    parsed = refused = 0
    for trial in range(3000):
        data = bytearray(rng.choice(seeds))
        kind = trial % 4
        if kind == 0:
            for _ in range(rng.randint(1, 6)):
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        elif kind == 1:
            cut = rng.randrange(len(data))
            data = (
                data[:cut] if rng.random() < 0.5 else data[:cut] + rng.randbytes(rng.randint(1, 12))
            )
        elif kind == 2:
            offset = rng.randrange(0, max(1, len(data) - 4))
            data[offset : offset + 4] = struct.pack(
                ">i", rng.choice([-4, -1, 0, 3, 2**31 - 1, -(2**31)])
            )
        else:
            data = bytearray(rng.choice([b"/", b"#bundle\x00"]) + rng.randbytes(rng.randint(0, 64)))
        try:
            parse_vmc(bytes(data))
            parsed += 1
        except ProtocolError:
            refused += 1
        r.feed(bytes(data))
    assert parsed > 200 and refused > 300
    assert r.datagrams == 3000 and r.malformed > 300  # mutated addresses count as ignored


def test_vmc_input_wrapper() -> None:
    source = VmcInput()
    (p,) = [q for d in vmc_bundles(NEUTRAL) for q in source.feed(d)]
    np.testing.assert_allclose(p, NEUTRAL, atol=1e-9)
    assert source.feed(b"junk") == [] and source.malformed == 1 and source.last_error
    assert source.counters()["frames"] == 1
