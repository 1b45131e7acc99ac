"""The sender's wire side keeps its bytes: datagrams recorded for fixed inputs.

The digests were recorded from the encoders before the FAP sequencing moved into
``protocol.SenderSession`` (issue 15); any change to a datagram of ours or of FAP frames
shows here. The stream id is fixed through the one seam both versions share (the random
id comes from ``secrets.randbelow``).
"""

from __future__ import annotations

import hashlib
import secrets
from collections.abc import Iterator

import numpy as np
import pytest

from inkface.protocol import (
    KIND_FAP,
    PARAMETERS,
    SenderSession,
    SenderSessionConfig,
    fap_frame_from_parameters,
)
from inkface.sender.wire import make_encoder

STREAM_ID = 0x5A
KEY = b"0123456789abcdef0123456789abcdef"
Frame = tuple[np.ndarray | None, bool, float]


@pytest.fixture(autouse=True)
def _fixed_stream_id(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(secrets, "randbelow", lambda n: STREAM_ID % n)


def _frames(count: int, fps: float, seed: int = 1) -> Iterator[Frame]:
    """Varied faces at ``fps`` from t = 1000.0123 s: every 7th frame has no face, every
    11th has parameters but is not tracked, every 13th is out of range (saturating)."""
    rng = np.random.default_rng(seed)
    low = np.array([p.low for p in PARAMETERS])
    high = np.array([p.high for p in PARAMETERS])
    for i in range(count):
        values = low + rng.random(10) * (high - low)
        if i % 13 == 12:
            values = values + (high - low) * rng.choice([-1.0, 1.0], 10)
        now = 1000.0123 + i / fps
        if i % 7 == 6:
            yield None, False, now
        else:
            yield values, i % 11 != 10, now


def _stream(fmt: str, fps: float, count: int, **options: object) -> list[bytes]:
    encoder = make_encoder(fps, fmt, **options)  # type: ignore[arg-type]
    datagrams: list[bytes] = []
    now = 0.0
    for params, tracked, now in _frames(count, fps):
        datagrams += encoder.encode(params, tracked, now)[1]
    return datagrams + encoder.flush(now)


def _digest(datagrams: list[bytes]) -> str:
    joined = b"".join(len(d).to_bytes(2, "big") + d for d in datagrams)
    return hashlib.sha256(joined).hexdigest()[:32]


FAP_SHORT = [
    "54005a0bb8000000424cb5340a74e028304e649f8941e679907e40",
    "54015a0bb8000001426db5f20cf7c03045dd72c2e855e4f9381120",
    "5002b50f49745d28f41ffec3558bc57157e900",
    "5003b601b0f81ec173ce0960691e04011083c0",
    "5004b0676d81bdb8681a870376223c0f149b20",
    "5005b5e22df780bf5252e85c67805695b5d920",
    "500600",
    "5007b7a5b7febee72e351e3cdde0651944cf60",
    "5008b09f70029dc7464d9481381da96a5507e0",
    "54095a0bb80000094378b1941886406031d8f7e136801e079605c0",
]
"""The FAP datagrams of ``_stream("fap", 30.0, 10, keys=8)`` in full, for a readable diff."""

GOLDEN: dict[str, tuple[str, float, int, dict[str, object], int, str]] = {
    # name: (format, fps, frames, make_encoder options, datagrams, digest of their bytes)
    "fap 30 fps": ("fap", 30.0, 95, {}, 95, "e08ca38f87f29a3e4bd42b2653e63384"),
    "fap 15 fps, 3 a datagram, keys every 5, signed": (
        "fap",
        15.0,
        64,
        {"per_datagram": 3, "keys": 5, "key": KEY, "clock": lambda: 1234.5},
        22,
        "d5b0214544fff2c4bef7a779776947ff",
    ),
    "fap 10 fps, 2 a datagram, signed without a clock": (
        "fap",
        10.0,
        33,
        {"per_datagram": 2, "key": KEY},
        17,
        "a37bc61b726df008bc9e5d5db322f2d3",
    ),
    "ours 30 fps": ("ours", 30.0, 95, {}, 95, "f5bb0f9dae855d7862d29cf850823d0e"),
    "ours 30 fps, signed (3 a datagram)": (
        "ours",
        30.0,
        80,
        {"key": KEY, "clock": lambda: 1234.5},
        27,
        "9f635c29ad5b7510d1c86db0224f1c3a",
    ),
    "ours 10 fps, 2 a datagram, keys every 7": (
        "ours",
        10.0,
        45,
        {"per_datagram": 2, "keys": 7},
        23,
        "d10db4a67335698197f99917876bbecf",
    ),
    "ours 10 fps on an 800-baud line": (
        "ours",
        10.0,
        120,
        {"link_baud": 800.0},
        120,
        "2e956103a165fd01e4b8e49fe0e3e963",
    ),
    "ours 30 fps on a 2400-baud line, 1 a datagram, signed": (
        "ours",
        30.0,
        120,
        {"link_baud": 2400.0, "per_datagram": 1, "key": KEY, "clock": lambda: 99.0},
        120,
        "9e3288b46d738f215f74cf8987ddc1be",
    ),
}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_datagrams_are_the_recorded_bytes(name: str) -> None:
    fmt, fps, count, options, sent, digest = GOLDEN[name]
    datagrams = _stream(fmt, fps, count, **options)
    assert (len(datagrams), _digest(datagrams)) == (sent, digest)


def test_the_first_fap_datagrams_are_the_recorded_bytes() -> None:
    assert [d.hex() for d in _stream("fap", 30.0, 10, keys=8)] == FAP_SHORT


def test_a_fap_session_makes_the_encoders_bytes() -> None:
    """SenderSession with FAP payloads, fed the frames the encoder builds, sends the same."""
    session = SenderSession(
        SenderSessionConfig(fps=30.0, key_interval=8, stream_id=STREAM_ID, kind=KIND_FAP)
    )
    datagrams: list[bytes] = []
    for params, tracked, now in _frames(10, 30.0):
        frame = fap_frame_from_parameters(params) if tracked and params is not None else None
        datagrams += session.push_fap(frame, now)
    assert [d.hex() for d in datagrams] == FAP_SHORT
