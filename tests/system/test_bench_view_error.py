"""``inkface bench link``'s figures from made-up deliveries: the viewer error (newest arrived
frame against newest captured) and the frames behind key datagrams."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from inkface.bench.link import _view_error
from inkface.protocol import dequantise


def _receiver(frames: dict[int, tuple[int, ...]], arrivals: dict[int, float]) -> Any:
    return SimpleNamespace(
        frames={c: (codes, 0.0) for c, codes in frames.items()}, arrivals=arrivals
    )


def test_a_prompt_exact_stream_has_no_view_error() -> None:
    codes = [tuple([100 + i] * 10) for i in range(10)]
    values = [dequantise(np.array(c, np.uint8)) for c in codes]
    times = [i * 0.1 for i in range(10)]
    receiver = _receiver(dict(enumerate(codes)), {i: t for i, t in enumerate(times)})
    assert _view_error(receiver, times, list(values)) == {
        "view_error_codes_mean": 0.0,
        "view_error_codes_p95": 0.0,
    }


def test_a_late_stream_shows_the_previous_frame_for_its_latency() -> None:
    """Codes step by 4 every 100 ms and arrive 50 ms late: half the time the viewer sees
    the previous frame (4 codes off), half the time the current one."""
    codes = [tuple([100 + 4 * i] * 10) for i in range(11)]
    values = [dequantise(np.array(c, np.uint8)) for c in codes]
    times = [i * 0.1 for i in range(11)]
    receiver = _receiver(dict(enumerate(codes)), {i: t + 0.05 for i, t in enumerate(times)})
    result = _view_error(receiver, times, list(values))
    assert result["view_error_codes_mean"] == pytest.approx(2.0, abs=0.3)
    assert result["view_error_codes_p95"] == 4.0
    # the face is lost after frame 4 (the receiver is fed other codes): the viewer's
    # picture is compared with the last tracked frame
    untracked = values[:5] + [None] * 6
    assert _view_error(receiver, times, untracked)["view_error_codes_mean"] > 5


def test_the_frames_behind_each_key_datagram_are_told_apart() -> None:
    """Frames of a key datagram and of the datagram right after it are marked (on a slow
    line both wait for the key's 21 bytes); with three frames per datagram, all three."""
    from inkface.bench.link import _Sent
    from inkface.protocol import SenderSession, SenderSessionConfig

    for per, expected in ((1, {0, 1, 4, 5}), (3, {0, 1, 2, 3, 4, 5, 12, 13, 14, 15, 16, 17})):
        session = SenderSession(
            SenderSessionConfig(fps=10, frames_per_datagram=per, startup_keys=1)
        )
        sent = _Sent()
        for i in range(8 * per):
            if i == 4 * per:
                session.request_key()
            sent.frame(np.zeros(10, np.uint8), None, i / 10)
            sent.datagrams(session.push((100,) * 10, True, i / 10))
        assert sent.behind_keys == expected
        assert sent.payload > 0


def test_late_frames_are_split_by_what_made_them_late() -> None:
    """Ten frames 100 ms apart, decoded 70 ms after capture, except: the key datagram's
    frame and the next (210, 140 ms), frame 5 (130 ms, of which the receiver's thread woke
    50 ms late) and frame 7 (130 ms, 10 ms of it the receiver's)."""
    from inkface.bench._link_far import FarEndResult
    from inkface.bench.link import _latency, _Sent
    from inkface.bench.linkemu import LinkStats

    sent = _Sent(times=[i * 0.1 for i in range(10)], behind_keys={0, 1})
    delay = {0: 0.21, 1: 0.14, 5: 0.13, 7: 0.13}
    seen = FarEndResult(
        frames={c: ((100,) * 10, 0.0) for c in range(10)},
        arrivals={c: c * 0.1 + delay.get(c, 0.07) for c in range(10)},
        counters={},
        link=LinkStats(),
        late={c: {5: 0.05, 7: 0.01}.get(c, 0.0) for c in range(10)},
    )
    result = _latency(seen, sent)
    assert result["frames_over_100ms"] == 4
    assert result["frames_over_100ms_behind_keys"] == 2
    assert result["frames_over_100ms_receiver_late"] == 1
    assert result["receiver_late_ms_max"] == 50.0
