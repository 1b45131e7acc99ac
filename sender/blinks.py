"""Natural blinks for a face that no camera sees (speech, voice only).

This file knows what a blink looks like in time and how often people blink; it knows
nothing about clocks, audio or the network: time is passed in (``eyelid(t)``).

People at rest and in conversation blink about 15 to 20 times a minute; the gaps are
irregular (a gamma distribution, shape 3, mean ``mean_interval_s``, never under
``min_interval_s``) and a blink is asymmetric: the lid falls in about 75 ms, stays shut a
few tens of ms and rises in about 150 ms. ``Blinker`` draws that schedule from a seeded
generator, so a recording made twice from the same text is the same file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from inkface.protocol import NEUTRAL, param_index

__all__ = ["BlinkConfig", "Blinker", "eyelid_track"]

_EYELID_OPEN = float(NEUTRAL[param_index("eyelid_left")])


@dataclass(frozen=True, slots=True)
class BlinkConfig:
    """How the eyes blink."""

    mean_interval_s: float = 3.6
    """Mean time from one blink to the next, seconds (about 17 a minute)."""
    min_interval_s: float = 1.0
    """Shortest gap between blinks, seconds."""
    close_s: float = 0.075
    """Lid falling, seconds."""
    shut_s: float = 0.04
    """Lid down, seconds."""
    open_s: float = 0.15
    """Lid rising, seconds."""
    open_lid: float = _EYELID_OPEN
    """Eyelid opening between blinks, IPD (the neutral 0.11)."""
    shut_lid: float = 0.015
    """Eyelid opening when shut, IPD (the art sets' closed eyes)."""
    first_s: float = 0.8
    """When the first blink may come, at the earliest, seconds."""


class Blinker:
    """The eyelid opening at any time; times must not go backwards by more than a blink."""

    def __init__(self, config: BlinkConfig | None = None, seed: int = 0) -> None:
        self.config = config or BlinkConfig()
        self._rng = np.random.default_rng(seed)
        self._starts: list[float] = [self.config.first_s + self._gap() / 2]

    def _gap(self) -> float:
        shape = 3.0
        gap = float(self._rng.gamma(shape, self.config.mean_interval_s / shape))
        return max(self.config.min_interval_s, gap)

    def eyelid(self, t: float) -> float:
        """The eyelid opening (IPD) at ``t`` seconds from the start."""
        while self._starts[-1] <= t:
            self._starts.append(self._starts[-1] + self._gap())
        blink_length = self.config.close_s + self.config.shut_s + self.config.open_s
        for start in reversed(self._starts):
            if start <= t:
                return self._shape(t - start) if t - start < blink_length else self.config.open_lid
        return self.config.open_lid

    def _shape(self, since: float) -> float:
        """The lid ``since`` seconds into a blink (smooth cosine ramps)."""
        c = self.config
        if since < c.close_s:
            closed = 0.5 - 0.5 * np.cos(np.pi * since / c.close_s)
        elif since < c.close_s + c.shut_s:
            closed = 1.0
        else:
            closed = 0.5 + 0.5 * np.cos(np.pi * (since - c.close_s - c.shut_s) / c.open_s)
        return float(c.open_lid + (c.shut_lid - c.open_lid) * closed)


def eyelid_track(
    frames: int, fps: float, seed: int = 0, config: BlinkConfig | None = None
) -> npt.NDArray[np.float64]:
    """(frames,) eyelid openings (IPD) for frames at ``k / fps``, from one ``Blinker``."""
    blinker = Blinker(config, seed)
    return np.array([blinker.eyelid(k / fps) for k in range(frames)], dtype=np.float64)
