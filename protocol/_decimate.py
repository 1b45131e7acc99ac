"""Rate decimation: every ``factor`` input frames become one, averaged in physical units.

This file knows how groups of frames are averaged (docs/protocol.md section 5); it knows
nothing about quantisation (done after, by the sender) or time.

A group is ``factor`` consecutive input frames; a partial group at the end is dropped, so
``n`` frames give ``n // factor``. The output frame is tracked when at least one frame of
its group is tracked, and is then the mean of the group's tracked frames only (untracked
frames carry no measurement; a face lost for one frame of three still gives a face). A
group with no tracked frame gives an untracked frame (values NaN).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._params import PARAM_COUNT

__all__ = ["Decimator", "decimate"]

FloatArray = npt.NDArray[np.float64]


def _check_factor(factor: int) -> int:
    if isinstance(factor, bool) or not isinstance(factor, int | np.integer) or factor < 1:
        raise ProtocolError(f"decimation factor is {factor!r}, it must be an integer >= 1")
    return int(factor)


def decimate(
    parameters: npt.ArrayLike, tracked: npt.ArrayLike | None, factor: int
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """(N, 10) physical values and (N,) tracked flags -> (N // factor, 10), (N // factor,).

    ``tracked`` None means "tracked where no value is NaN". Untracked output rows are NaN.
    """
    factor = _check_factor(factor)
    values = np.asarray(parameters, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != PARAM_COUNT:
        raise ProtocolError(f"parameters have shape {values.shape}, expected (N, {PARAM_COUNT})")
    ok = ~np.isnan(values).any(axis=1)
    flags = ok if tracked is None else np.asarray(tracked, dtype=np.bool_) & ok
    if flags.shape != (len(values),):
        raise ProtocolError(f"tracked has shape {flags.shape}, expected ({len(values)},)")
    groups = len(values) // factor
    used = groups * factor
    grouped = np.where(flags[:used, None], values[:used], 0.0).reshape(groups, factor, PARAM_COUNT)
    weights = flags[:used].reshape(groups, factor).sum(axis=1)
    out = np.full((groups, PARAM_COUNT), np.nan)
    good = weights > 0
    out[good] = grouped[good].sum(axis=1) / weights[good, None]
    return out, good


class Decimator:
    """Streaming form of ``decimate``: ``push`` one frame, get an output frame every ``factor``.

    ``push`` returns None until a group is complete, then ``(values (10,), tracked)``.
    """

    def __init__(self, factor: int) -> None:
        self.factor = _check_factor(factor)
        self._sum = np.zeros(PARAM_COUNT)
        self._tracked = 0
        self._count = 0

    def push(self, values: npt.ArrayLike | None, tracked: bool) -> tuple[FloatArray, bool] | None:
        """Add one input frame (``values`` ignored when not tracked)."""
        if tracked:
            array = np.asarray(values, dtype=np.float64)
            if array.shape != (PARAM_COUNT,):
                raise ProtocolError(
                    f"parameters have shape {array.shape}, expected ({PARAM_COUNT},)"
                )
            if np.isnan(array).any():
                raise ProtocolError("a tracked frame holds NaN; mark it untracked instead")
            self._sum += array
            self._tracked += 1
        self._count += 1
        if self._count < self.factor:
            return None
        if self._tracked:
            result = (self._sum / self._tracked, True)
        else:
            result = (np.full(PARAM_COUNT, np.nan), False)
        self.reset()
        return result

    def reset(self) -> None:
        """Forget a partial group."""
        self._sum = np.zeros(PARAM_COUNT)
        self._tracked = 0
        self._count = 0
