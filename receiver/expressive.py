"""Expressive rendering (``--expressive``): at strongly raised brows the drawing jitters
and shifts towards red.

Buck et al. (NPAR 2000) end with this idea as future work: the rendering itself, not only
the drawings, could carry the performance, e.g. "jittering and reddening" the face when
the performer is excited. Here the cue is the brows: their mean height above the pupils
(parameters 5 and 6, in IPD) past ``ONSET`` starts the effect and at ``FULL`` it is at
full strength (the bundled sets draw surprised eyes at 0.40 IPD, neutral at 0.28).

Both effects are applied where the canvas is placed into the output (stage 5), so every
renderer does the same thing:

- **jitter**: the canvas -> output matrix moves by up to ``JITTER_PX`` output pixels (per
  480 px of output height) and turns by up to ``JITTER_RAD``, a new random pose every
  ``JITTER_HOLD`` frames, drawn from the frame index (deterministic: a render of the same
  frames gives the same pixels);
- **red**: the face's premultiplied colour moves towards red: red rises towards the
  alpha by ``RED_GAIN`` * strength, green and blue fall by ``GREEN_BLUE_LOSS`` *
  strength (black ink turns dark red, white paper pink; the background is untouched).

numpy only; the GL renderer passes ``red_factors`` to its shader as uniforms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "FULL",
    "ONSET",
    "ExpressiveEffect",
    "expressive_effect",
    "expressive_strength",
    "redden",
]

BROW_INDICES = (5, 6)
"""brow_left, brow_right (protocol.PARAMETERS)."""
ONSET = 0.40
"""Mean brow height (IPD) where the effect starts (neutral is 0.28)."""
FULL = 0.56
"""Mean brow height (IPD) where it is at full strength."""
JITTER_PX = 6.0
"""Largest shift at full strength, output pixels per 480 px of output height."""
JITTER_RAD = 0.03
"""Largest turn at full strength (about 1.7 degrees)."""
JITTER_HOLD = 2
"""Frames each jittered pose is held (a drawn "boil" at 15 poses a second at 30 fps)."""
RED_GAIN = 0.45
GREEN_BLUE_LOSS = 0.5


@dataclass(frozen=True, slots=True)
class ExpressiveEffect:
    """What one frame gets: ``strength`` in [0, 1], and the jitter it implies."""

    strength: float
    shift: tuple[float, float] = (0.0, 0.0)
    """Output pixels."""
    angle: float = 0.0
    """Radians, about the output's centre."""

    @property
    def active(self) -> bool:
        return self.strength > 0.0

    def red_factors(self) -> tuple[float, float]:
        """(red gain, green/blue loss) at this strength (the shader's uniforms)."""
        return RED_GAIN * self.strength, GREEN_BLUE_LOSS * self.strength

    def jitter(
        self, matrix: npt.NDArray[np.float64], size: tuple[int, int]
    ) -> npt.NDArray[np.float64]:
        """The (2, 3) canvas -> output matrix turned and shifted by this frame's jitter."""
        if not self.active:
            return matrix
        centre = np.array([size[0] / 2.0, size[1] / 2.0])
        cos, sin = np.cos(self.angle), np.sin(self.angle)
        turn = np.array([[cos, -sin], [sin, cos]])
        linear = turn @ matrix[:, :2]
        offset = turn @ (matrix[:, 2] - centre) + centre + np.asarray(self.shift)
        return np.concatenate([linear, offset[:, None]], axis=1)


def expressive_strength(params: npt.ArrayLike) -> float:
    """[0, 1]: how far the mean brow height is from ``ONSET`` towards ``FULL`` (smoothstep)."""
    values = np.asarray(params, dtype=np.float64)
    brows = values[list(BROW_INDICES)]
    if not np.all(np.isfinite(brows)):
        return 0.0
    t = float(np.clip((brows.mean() - ONSET) / (FULL - ONSET), 0.0, 1.0))
    return t * t * (3.0 - 2.0 * t)


def expressive_effect(
    params: npt.ArrayLike, frame_index: int, size: tuple[int, int]
) -> ExpressiveEffect:
    """The effect for one frame of ``size`` (width, height) output pixels."""
    strength = expressive_strength(params)
    if strength <= 0.0:
        return ExpressiveEffect(0.0)
    rng = np.random.default_rng([0x1F4CE, max(int(frame_index), 0) // JITTER_HOLD])
    dx, dy, turn = rng.uniform(-1.0, 1.0, size=3)
    reach = strength * JITTER_PX * size[1] / 480.0
    return ExpressiveEffect(
        strength, (float(dx * reach), float(dy * reach)), float(turn * strength * JITTER_RAD)
    )


def redden(face: npt.NDArray[np.float32], effect: ExpressiveEffect) -> npt.NDArray[np.float32]:
    """(..., 4) premultiplied RGBA floats in [0, 1], moved towards red (a new array)."""
    if not effect.active:
        return face
    gain, loss = effect.red_factors()
    out = face.copy()
    alpha = face[..., 3]
    out[..., 0] = face[..., 0] + gain * (alpha - face[..., 0])
    out[..., 1:3] = face[..., 1:3] * (1.0 - loss)
    return out
