"""The receiver's playout core (sans-IO): timing policy with made-up clocks."""

from __future__ import annotations

import numpy as np
import pytest

from inkface.protocol import NEUTRAL
from inkface.receiver.playout import Playout, PlayoutConfig

DT = 1 / 30


def _params(k: int) -> np.ndarray:
    p = NEUTRAL.copy()
    p[9] = 0.15 + 0.01 * (k % 50)  # lower lip moves every frame
    p[0] = 0.3 + 0.001 * k
    return p


def _run(playout: Playout, frames: dict[int, float], until: float, tick: float = DT / 2):
    """Push frame k (media time k*DT) at its arrival time; render every tick."""
    events = sorted((arrival, k) for k, arrival in frames.items())
    out, i, step, now = [], 0, 0, 0.0
    while now <= until:
        while i < len(events) and events[i][0] <= now:
            k = events[i][1]
            playout.push(k * DT, _params(k), True, events[i][0])
            i += 1
        out.append((now, playout.expression_at(now)))
        step += 1
        now = round(step * tick, 9)
    return out


def test_nothing_received_is_neutral() -> None:
    e = Playout().expression_at(5.0)
    assert e.state == "neutral"
    np.testing.assert_array_equal(e.params, NEUTRAL)


def test_steady_stream_plays_every_frame_in_order_with_small_delay() -> None:
    playout = Playout()
    frames = {k: 10.0 + k * DT + 0.002 for k in range(60)}
    out = _run(playout, frames, 10.0 + 60 * DT)
    live = [(now, e) for now, e in out if now > 10.2 and now < 11.9]
    assert all(e.state == "live" for _, e in live)
    times = [e.media_time for _, e in live]
    assert times == sorted(times)
    # playout delay stays near the configured minimum (one frame) on a clean link
    for now, e in live:
        assert now - 10.0 - e.media_time == pytest.approx(DT + 0.002, abs=0.02)


def test_first_frame_is_shown_at_once() -> None:
    playout = Playout()
    playout.push(0.0, _params(0), True, 1.0)
    e = playout.expression_at(1.0)
    assert e.state == "live"
    np.testing.assert_allclose(e.params, _params(0))


def test_short_gap_is_interpolated() -> None:
    playout = Playout(PlayoutConfig(min_delay_s=0.2))
    frames = {k: k * DT for k in range(30) if not 10 <= k < 14}
    out = _run(playout, frames, 30 * DT)
    gap = [e for _, e in out if 10 * DT < e.media_time < 13 * DT]
    assert gap and all(e.state == "interpolated" for e in gap)
    e = gap[len(gap) // 2]
    u = (e.media_time - 9 * DT) / (5 * DT)
    np.testing.assert_allclose(e.params, _params(9) + (_params(14) - _params(9)) * u)


def test_loss_holds_then_eases_to_neutral_then_resumes_within_one_frame() -> None:
    config = PlayoutConfig(hold_s=0.3, ease_s=0.3)
    playout = Playout(config)
    frames = {k: round(k * DT, 9) for k in range(30)}
    frames.update({k: round(k * DT, 9) for k in range(90, 120)})  # 2 s outage
    out = _run(playout, frames, 120 * DT, tick=DT)
    by_time = dict(out)

    def at(t: float):
        return min(by_time.items(), key=lambda kv: abs(kv[0] - t))[1]

    held = at(29 * DT + 0.2)
    assert held.state == "held"
    np.testing.assert_allclose(held.params, _params(29))
    assert at(29 * DT + 0.5).state == "easing"
    neutral = at(2.5)
    assert neutral.state == "neutral"
    np.testing.assert_array_equal(neutral.params, NEUTRAL)
    # the first render tick at or after frame 90's arrival shows frame 90 exactly
    first = next(e for now, e in out if now >= 90 * DT - 1e-9)
    assert first.state == "live"
    np.testing.assert_allclose(first.params, _params(90))


def test_reordered_and_duplicated_frames_come_out_in_order() -> None:
    rng = np.random.default_rng(1)
    playout = Playout(PlayoutConfig(max_delay_s=0.2))
    frames = {k: k * DT + rng.uniform(0, 0.05) for k in range(90)}
    out = _run(playout, frames, 95 * DT)
    for k in range(0, 90, 7):
        playout.push(k * DT, _params(k), True, 95 * DT)  # late duplicates
    times = [e.media_time for _, e in out]
    assert times == sorted(times)
    assert playout.counters.late + playout.counters.duplicates >= 12
    assert 0.04 <= playout.delay_s <= 0.2
    steady = [e for now, e in out if now > 1.0]
    assert sum(e.state == "live" for e in steady) >= 0.9 * len(steady)


def test_untracked_frames_hold_then_ease() -> None:
    playout = Playout(PlayoutConfig(hold_s=0.2, ease_s=0.2))
    now = 0.0
    for k in range(60):
        playout.push(k * DT, _params(min(k, 19)), k < 20, k * DT)
        now = k * DT
    e = playout.expression_at(now + DT)
    assert e.state == "neutral"


def test_new_timeline_without_restart_event_is_followed() -> None:
    playout = Playout()
    for k in range(100, 160):
        playout.push(k * DT, _params(k), True, k * DT)
        playout.expression_at(k * DT)
    for j, k in enumerate(range(0, 10)):
        playout.push(k * DT, _params(k), True, 160 * DT + j * DT)
    e = playout.expression_at(170 * DT)
    assert e.media_time < 1.0
    assert playout.counters.resets == 1


def test_buffer_is_bounded_under_a_flood_of_future_frames() -> None:
    playout = Playout(PlayoutConfig(max_frames=64))
    for k in range(10_000):
        playout.push(k * DT, _params(k), True, 0.0)
    assert playout.buffered() == 64
    assert playout.counters.overflow == 10_000 - 64
