"""The receiver's render governor: how often and how large to render when the CPU is short.

This file knows the degradation policy; it knows nothing about GL, sockets or sinks, and
never reads a clock: every call takes ``now`` (seconds, any monotonic origin) and the
measured cost of a frame (render plus sink, seconds).

The levels, from best to cheapest, step the render rate down first and then the render
size (drawn smaller and scaled up to the output)::

    level 0: fps          scale 1      (30 fps stream: 30)
    level 1: fps / 2      scale 1      (15)
    level 2: fps / 3      scale 1      (10)
    level 3: fps / 3      scale 1/2    (10, a quarter of the pixels)

A frame "fits" a level when it costs at most ``budget`` of that level's period. The
governor steps down one level when the median of the recent costs does not fit the
current level, and up one level when it would fit the level above with room to spare
(``headroom``), each no sooner than ``dwell_s`` after the last change; a step up that
had to be undone doubles the wait before the next one (up to ``max_dwell_s``), so a
machine on the edge does not flap. Ticks that still come too late are skipped by the
render loop, which always draws the newest expression.
"""

from __future__ import annotations

import statistics
from collections import deque
from dataclasses import dataclass

__all__ = ["GovernorConfig", "Level", "RenderGovernor"]


@dataclass(frozen=True, slots=True)
class Level:
    """One rung: a render rate and a render scale (1 = the output size)."""

    fps: float
    scale: float

    @property
    def period(self) -> float:
        return 1.0 / self.fps


@dataclass(frozen=True, slots=True)
class GovernorConfig:
    """Degradation policy."""

    fps: float = 30.0
    """The target render rate (level 0). Default 30."""
    degrade: bool = True
    """Whether to step down at all; False keeps level 0 only. Default True."""
    allow_scale: bool = True
    """Whether the last rung (render smaller, scale up) may be used. Default True."""
    budget: float = 0.85
    """A frame fits a level when its cost is at most this fraction of the period."""
    headroom: float = 0.7
    """Step up only when the cost is below this fraction of the upper level's period
    (at the upper level's scale, estimated from the area ratio)."""
    window: int = 12
    """Recent frame costs the median is taken over (frames). Default 12."""
    dwell_s: float = 1.5
    """Least time between two level changes (s). Default 1.5."""
    max_dwell_s: float = 20.0
    """Longest wait before retrying a step up that failed (s). Default 20."""


def _levels(config: GovernorConfig) -> tuple[Level, ...]:
    fps = config.fps
    if not config.degrade:
        return (Level(fps, 1.0),)
    rates = [fps] + [fps / k for k in (2, 3) if fps / k >= 5.0]
    levels = [Level(rate, 1.0) for rate in rates]
    if config.allow_scale:
        levels.append(Level(rates[-1], 0.5))
    return tuple(levels)


class RenderGovernor:
    """Picks the render level from measured frame costs (see the module docstring)."""

    def __init__(self, config: GovernorConfig | None = None) -> None:
        self.config = config or GovernorConfig()
        self.levels = _levels(self.config)
        self.index = 0
        self.changes = 0
        self._costs: deque[float] = deque(maxlen=self.config.window)
        self._changed_at = -float("inf")
        self._up_wait = self.config.dwell_s
        self._stepped_up_at: float | None = None

    @property
    def level(self) -> Level:
        return self.levels[self.index]

    @property
    def degraded(self) -> list[str]:
        """The active steps, e.g. ``["fps:15"]`` or ``["fps:10", "scale:0.5"]``."""
        level, top = self.level, self.levels[0]
        steps = []
        if level.fps < top.fps:
            steps.append(f"fps:{level.fps:g}")
        if level.scale < 1.0:
            steps.append(f"scale:{level.scale:g}")
        return steps

    def observe(self, cost_s: float, now: float) -> bool:
        """Note one frame's cost; True if the level changed."""
        self._costs.append(max(0.0, float(cost_s)))
        if len(self._costs) < self._costs.maxlen // 2:  # type: ignore[operator]
            return False
        if now - self._changed_at < self.config.dwell_s:
            return False
        cost = statistics.median(self._costs)
        if cost > self.config.budget * self.level.period and self.index + 1 < len(self.levels):
            self._step(+1, now)
            return True
        if self.index > 0 and now - self._changed_at >= self._up_wait:
            upper = self.levels[self.index - 1]
            area = (upper.scale / self.level.scale) ** 2
            if cost * area < self.config.headroom * upper.period:
                self._step(-1, now)
                return True
        return False

    def _step(self, direction: int, now: float) -> None:
        if direction > 0 and self._stepped_up_at is not None:
            if now - self._stepped_up_at < 2 * self._up_wait:  # the step up did not hold
                self._up_wait = min(2 * self._up_wait, self.config.max_dwell_s)
            self._stepped_up_at = None
        elif direction < 0:
            self._stepped_up_at = now
        self.index += direction
        self.changes += 1
        self._changed_at = now
        self._costs.clear()
