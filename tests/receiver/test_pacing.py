"""The render governor: step the rate, then the size, down when frames cost too much, and
back up when there is room (time is passed in; no clock)."""

from __future__ import annotations

from inkface.receiver.pacing import GovernorConfig, Level, RenderGovernor


def _feed(governor: RenderGovernor, cost: float, start: float, seconds: float) -> float:
    """Frames of ``cost`` s at the governor's own rate for ``seconds``; the end time."""
    now = start
    while now < start + seconds:
        now += max(cost, governor.level.period)
        governor.observe(cost, now)
    return now


def test_the_levels_step_the_rate_first_then_the_size() -> None:
    governor = RenderGovernor(GovernorConfig(fps=30.0))
    assert governor.levels == (
        Level(30.0, 1.0),
        Level(15.0, 1.0),
        Level(10.0, 1.0),
        Level(10.0, 0.5),
    )
    assert RenderGovernor(GovernorConfig(fps=10.0, allow_scale=False)).levels == (
        Level(10.0, 1.0),
        Level(5.0, 1.0),
    )


def test_cheap_frames_stay_at_the_top() -> None:
    governor = RenderGovernor()
    _feed(governor, 0.008, 0.0, 30.0)
    assert governor.index == 0 and governor.degraded == [] and governor.changes == 0


def test_a_slow_renderer_steps_down_one_level_at_a_time_to_what_fits() -> None:
    governor = RenderGovernor()
    now = _feed(governor, 0.050, 0.0, 1.0)  # 50 ms: too slow for 30 fps (26.7 ms budget)
    assert governor.level.fps == 15.0  # one step, not straight to the bottom
    now = _feed(governor, 0.050, now, 10.0)  # 50 ms fits 15 fps (53 ms budget): stays
    assert governor.level == Level(15.0, 1.0) and governor.degraded == ["fps:15"]
    _feed(governor, 0.200, now, 20.0)  # 200 ms fits nothing: every step is taken
    assert governor.level == Level(10.0, 0.5)
    assert governor.degraded == ["fps:10", "scale:0.5"]


def test_it_steps_back_up_when_the_load_goes_away() -> None:
    governor = RenderGovernor()
    now = _feed(governor, 0.120, 0.0, 20.0)
    assert governor.index == len(governor.levels) - 1
    _feed(governor, 0.005, now, 30.0)
    assert governor.index == 0 and governor.degraded == []


def test_a_machine_on_the_edge_does_not_flap() -> None:
    governor = RenderGovernor()
    now = 0.0
    # the cost drops whenever the rate drops (a CPU shared with the frames themselves):
    # 35 ms at 30 fps, 12 ms at 15 fps, which would fit 30 fps with room to spare
    for _ in range(3000):
        cost = 0.035 if governor.index == 0 else 0.012
        now += max(cost, governor.level.period)
        governor.observe(cost, now)
    minutes = now / 60.0
    assert governor.changes / minutes < 8  # the retry wait doubles after each failed step up
