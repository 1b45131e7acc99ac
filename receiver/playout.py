"""The receiver's playout core: a jitter buffer that turns frames arriving at odd times
into one expression per render tick.

This file knows timing policy (buffering, interpolation, hold, easing to neutral); it
knows nothing about sockets, datagrams or rendering, and never reads a clock: every
call takes ``now`` (seconds, any monotonic origin). Media time is the sender's frame
clock in seconds (frame number / stream fps).

Per render tick ``expression_at(now)`` picks a position on the media timeline,
``position = now - base - delay``, where ``base`` is the smallest recent
``arrival - media_time`` (the network's fastest path) and ``delay`` the adaptive
jitter allowance (the 95th percentile of recent lateness, clamped to
``[min_delay_s, max_delay_s]``). Then, in order:

- frames on both sides of the position, no more than ``max_gap_s`` apart: linear
  interpolation (consecutive frames, or a short gap left by loss);
- a frame after the position but the gap is too long (the stream resumed after a long
  loss): jump to that frame at once ("back on the live expression within one frame");
- no frame after the position: hold the last one for ``hold_s``, then ease to
  ``protocol.NEUTRAL`` over ``ease_s`` (smoothstep);
- frames flagged "not tracked" count as missing for hold/ease, but not for loss.

The position never runs backwards. Work per pushed frame is O(log n) plus O(w) over a
bounded window (``window`` frames); the buffer holds at most ``max_frames``.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from inkface.protocol import NEUTRAL, PARAM_COUNT

__all__ = ["PlayoutConfig", "Playout", "Expression", "PlayoutCounters", "State"]

FloatArray = npt.NDArray[np.float64]
State = Literal["live", "interpolated", "held", "easing", "neutral"]


@dataclass(frozen=True, slots=True)
class PlayoutConfig:
    """Playout policy. Times in seconds."""

    frame_interval_s: float = 1 / 30
    """Nominal time between frames of the stream (1 / stream fps). Default 1/30."""
    min_delay_s: float = 1 / 30
    """Smallest jitter allowance added to the fastest path. Default one frame at 30 fps."""
    max_delay_s: float = 0.2
    """Largest jitter allowance (caps the extra latency under heavy jitter). Default 0.2."""
    max_gap_s: float = 0.25
    """Gaps up to this long between received frames are interpolated. Default 0.25."""
    hold_s: float = 0.4
    """With nothing newer, hold the last expression this long. Default 0.4."""
    ease_s: float = 0.6
    """Then ease to neutral over this long. Default 0.6."""
    window: int = 90
    """Recent arrivals used for base and delay estimates (frames). Default 90."""
    max_frames: int = 256
    """Buffer bound; the oldest frame goes first. Default 256."""


@dataclass(frozen=True, slots=True)
class Expression:
    """What to draw now."""

    params: FloatArray
    """(10,) float64, physical units."""
    state: State
    media_time: float
    """Position on the sender's timeline that this expression stands for (s)."""


@dataclass(slots=True)
class PlayoutCounters:
    pushed: int = 0
    late: int = 0  # older than what was already shown: dropped
    duplicates: int = 0  # same media time already buffered: dropped
    overflow: int = 0  # dropped to keep the buffer bounded
    jumps: int = 0  # jumps to a frame after a long gap
    resets: int = 0


@dataclass(slots=True)
class _Frame:
    media_time: float
    params: FloatArray
    tracked: bool


@dataclass(slots=True)
class _Timing:
    offsets: deque[float] = field(default_factory=deque)
    base: float | None = None
    delay: float = 0.0


_RESTART_S = 1.0  # three consecutive frames this far behind what was shown: a new timeline


def _smoothstep(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3 - 2 * u)


class Playout:
    """Jitter buffer + expression policy (see the module docstring)."""

    def __init__(self, config: PlayoutConfig | None = None) -> None:
        self.config = config or PlayoutConfig()
        self.counters = PlayoutCounters()
        self._times: list[float] = []
        self._frames: list[_Frame] = []
        self._timing = _Timing(delay=self.config.min_delay_s)
        self._shown = -np.inf
        self._last_tracked = -np.inf
        self._last_shown: FloatArray | None = None
        self._behind = 0
        self._behind_last = -np.inf

    # ------------------------------------------------------------------ input
    def reset(self) -> None:
        """Forget the timeline (the sender restarted its frame clock)."""
        self._times.clear()
        self._frames.clear()
        self._timing = _Timing(delay=self.config.min_delay_s)
        self._shown = -np.inf
        self._last_tracked = -np.inf
        self._last_shown = None
        self.counters.resets += 1

    def push(self, media_time: float, params: npt.ArrayLike, tracked: bool, now: float) -> bool:
        """Add a received frame; False if it was dropped (late, duplicate)."""
        values = np.asarray(params, dtype=np.float64)
        if values.shape != (PARAM_COUNT,):
            raise ValueError(f"params have shape {values.shape}, expected ({PARAM_COUNT},)")
        self.counters.pushed += 1
        if media_time < self._shown - _RESTART_S:
            step = media_time - self._behind_last
            consecutive = 0 < step <= 2.5 * self.config.frame_interval_s
            self._behind = self._behind + 1 if consecutive or not self._behind else 1
            self._behind_last = media_time
            if self._behind >= 3:  # a new timeline without a restart event
                self.reset()
        else:
            self._behind = 0
        self._observe(media_time, now)
        if media_time <= self._shown:
            self.counters.late += 1
            return False
        i = bisect.bisect_left(self._times, media_time)
        if i < len(self._times) and self._times[i] == media_time:
            self.counters.duplicates += 1
            return False
        self._times.insert(i, media_time)
        self._frames.insert(i, _Frame(media_time, values.copy(), bool(tracked)))
        if len(self._frames) > self.config.max_frames:
            del self._times[0], self._frames[0]
            self.counters.overflow += 1
        return True

    def _observe(self, media_time: float, now: float) -> None:
        t = self._timing
        t.offsets.append(now - media_time)
        while len(t.offsets) > self.config.window:
            t.offsets.popleft()
        offsets = np.fromiter(t.offsets, dtype=np.float64)
        t.base = float(offsets.min())
        lateness = float(np.quantile(offsets - t.base, 0.95)) + 0.25 * self.config.frame_interval_s
        target = min(max(lateness, self.config.min_delay_s), self.config.max_delay_s)
        # grow at once (to stop underruns), shrink slowly (to avoid skipping)
        t.delay = target if target > t.delay else 0.95 * t.delay + 0.05 * target

    # ------------------------------------------------------------------ output
    @property
    def delay_s(self) -> float:
        """Current jitter allowance."""
        return self._timing.delay

    def buffered(self) -> int:
        return len(self._frames)

    def expression_at(self, now: float) -> Expression:
        """The expression to render at ``now``."""
        base = self._timing.base
        if base is None or not self._frames:
            return self._idle(now)
        position = max(now - base - self._timing.delay, self._shown)
        i = bisect.bisect_right(self._times, position)
        prev = self._frames[i - 1] if i > 0 else None
        nxt = self._frames[i] if i < len(self._frames) else None
        if prev is None:
            assert nxt is not None
            if np.isfinite(self._shown) and nxt.media_time - self._shown <= self.config.max_gap_s:
                return Expression(self._last_params(), "held", position)
            return self._jump(nxt)
        self._prune(i - 1)
        if nxt is not None:
            gap = nxt.media_time - prev.media_time
            if gap <= self.config.max_gap_s + 1e-9:
                return self._between(prev, nxt, position)
            if position - prev.media_time >= self.config.frame_interval_s:
                return self._jump(nxt)
        return self._after(prev, position)

    def _between(self, prev: _Frame, nxt: _Frame, position: float) -> Expression:
        u = (position - prev.media_time) / (nxt.media_time - prev.media_time)
        params = prev.params + (nxt.params - prev.params) * u
        gap_frames = (nxt.media_time - prev.media_time) / self.config.frame_interval_s
        state: State = "live" if gap_frames < 1.5 else "interpolated"
        return self._finish(Expression(params, state, position), prev)

    def _after(self, prev: _Frame, position: float) -> Expression:
        age = position - prev.media_time
        state: State = "live" if age <= self.config.frame_interval_s else "held"
        return self._finish(self._aged(prev.params, age, position, state), prev)

    def _jump(self, frame: _Frame) -> Expression:
        self.counters.jumps += 1
        return self._finish(Expression(frame.params.copy(), "live", frame.media_time), frame)

    def _finish(self, expression: Expression, frame: _Frame) -> Expression:
        """Note what was shown; a frame without a face holds, then eases, like a loss."""
        self._shown = max(self._shown, expression.media_time)
        self._last_shown = expression.params
        if frame.tracked:
            self._last_tracked = max(self._last_tracked, frame.media_time)
            return expression
        age = expression.media_time - self._last_tracked
        aged = self._aged(expression.params, age, expression.media_time, expression.state)
        return aged if aged.state in ("easing", "neutral") else expression

    def _aged(self, params: FloatArray, age: float, position: float, state: State) -> Expression:
        c = self.config
        if age <= c.hold_s:
            return Expression(params, state, position)
        w = _smoothstep((age - c.hold_s) / c.ease_s) if c.ease_s > 0 else 1.0
        if w >= 1.0:
            return Expression(NEUTRAL.copy(), "neutral", position)
        return Expression(params * (1 - w) + NEUTRAL * w, "easing", position)

    def _last_params(self) -> FloatArray:
        return NEUTRAL.copy() if self._last_shown is None else self._last_shown

    def _prune(self, keep_from: int) -> None:
        if keep_from > 0:
            del self._times[:keep_from], self._frames[:keep_from]

    def _idle(self, now: float) -> Expression:
        return Expression(NEUTRAL.copy(), "neutral", float(self._shown))
