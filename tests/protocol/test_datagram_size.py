"""Datagram sizes before encoding: what the encoder makes, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from inkface.protocol import (
    AUTH_TAG_BYTES,
    Datagram,
    KeyFrame,
    StreamInfo,
    delta_datagram_bits,
    encode_datagram,
    frame_records,
    key_datagram_bytes,
)


def _encoded_bits(previous: np.ndarray, codes: np.ndarray, seq: int) -> int:
    before = tuple(int(c) for c in previous)
    records = frame_records(before, [(tuple(int(c) for c in codes), True)], False, seq)
    return 8 * len(encode_datagram(Datagram(seq=seq, frames=records)))


@pytest.mark.parametrize("seq", [*range(16), 127])  # every refresh slot, the six without one
def test_delta_bits_are_what_the_encoder_makes(seq: int) -> None:
    rng = np.random.default_rng(seq)
    previous = rng.integers(0, 256, 10)
    rows = [previous.copy()]  # unchanged: a repeat frame where there is no slot
    for scale in (1, 2, 5, 20, 60, 255):  # small deltas to escapes and wrap-arounds
        for _ in range(40):
            rows.append((previous + rng.integers(-scale, scale + 1, 10)) % 256)
    one = previous.copy()
    one[(seq + 1) % 10] += 1
    rows.append(one)
    codes = np.array(rows)
    got = delta_datagram_bits(previous, codes, seq)
    assert got.shape == (len(rows),)
    assert list(got) == [_encoded_bits(previous, row, seq) for row in codes]
    assert np.array_equal(codes, np.array(rows))  # the input is left alone


@pytest.mark.parametrize("tracked", [True, False])
@pytest.mark.parametrize("authenticated", [False, True])
def test_key_datagram_bytes_are_what_the_encoder_makes(tracked: bool, authenticated: bool) -> None:
    datagram = Datagram(
        seq=5,
        frames=(KeyFrame(tracked, (255,) * 10),),
        stream=StreamInfo(stream_id=1, fps_centi=3000, clock=7, timestamp_ms=9),
        auth_tag=bytes(AUTH_TAG_BYTES) if authenticated else None,
    )
    assert key_datagram_bytes(authenticated) == len(encode_datagram(datagram))
    assert key_datagram_bytes(authenticated) == (25 if authenticated else 21)
