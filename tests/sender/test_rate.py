"""The sender's rate control: its choices, checked against the real encoder's sizes.

The bit costs it uses are ``protocol.delta_datagram_bits`` (tests/protocol/test_datagram_size.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from inkface.protocol import Datagram, encode_datagram, frame_records, refresh_index
from inkface.sender._rate import RateControl, latency_budget_s


def _encoded_bits(previous: np.ndarray, codes: np.ndarray, seq: int) -> int:
    before = tuple(int(c) for c in previous)
    records = frame_records(before, [(tuple(int(c) for c in codes), True)], False, seq)
    return 8 * len(encode_datagram(Datagram(seq=seq, frames=records)))


def test_a_roomy_line_sends_the_exact_codes_with_the_refresh() -> None:
    rate = RateControl(100_000.0, max_latency_s=0.07)
    previous = np.full(10, 100, np.uint8)
    exact = np.array([100, 140, 60, 100, 100, 100, 255, 0, 100, 101], np.uint8)
    codes, refresh = rate.choose(previous, exact, 0.0, seq=3)
    assert np.array_equal(codes, exact) and refresh and rate.coarsened == 0


def test_a_busy_line_gets_the_closest_codes_that_fit() -> None:
    """800 baud, 70 ms: a datagram of at most 7 bytes. The choice fits, keeps the refresh
    slot's parameter exact, never moves a code past its target, and is the closest that
    fits (every less coarse candidate is too big)."""
    rate = RateControl(800.0, max_latency_s=0.07)
    rng = np.random.default_rng(7)
    for seq in range(64):
        previous = rng.integers(0, 256, 10).astype(np.uint8)
        exact = np.clip(previous + rng.integers(-40, 41, 10), 0, 255).astype(np.uint8)
        codes, refresh = rate.choose(previous, exact, float(seq), seq)
        assert refresh
        before, target, sent = (a.astype(int) for a in (previous, exact, codes))
        assert _encoded_bits(previous, codes, seq) / 800.0 <= 0.07
        assert np.all(np.abs(target - sent) <= np.abs(target - before))
        assert np.all((sent - before) * (target - before) >= 0)
        slot = refresh_index(seq % 128)
        if slot is not None:
            assert sent[slot] == target[slot]
        error = int(np.abs(target - sent).max())
        options = rate._candidates(before, target, slot)
        closer = options[np.abs(options - target).max(axis=1) < error]
        assert all(_encoded_bits(previous, row, seq) / 800.0 > 0.07 for row in closer)
    assert rate.coarsened > 0


def test_a_full_line_holds_the_frame_as_a_repeat() -> None:
    rate = RateControl(800.0, max_latency_s=0.07)
    rate.sent(bytes(21), 0.0)  # a key: the line is busy for 210 ms
    previous = np.full(10, 100, np.uint8)
    codes, refresh = rate.choose(previous, previous + 30, 0.1, seq=1)
    assert np.array_equal(codes, previous) and not refresh
    assert not rate.idle(0.2) and rate.idle(0.21)


def test_the_budget_leaves_room_off_the_line() -> None:
    assert [latency_budget_s(fps) for fps in (30, 15, 10)] == [0.07, 0.07, 0.07]
    assert latency_budget_s(5) == pytest.approx(0.14)
