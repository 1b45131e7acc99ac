"""The sender's rate control for a slow serial line: which codes a frame can afford.

This file knows the line model (bits / baud, one datagram after another) and which codes
to try; the bit cost of each is the protocol's (``protocol.delta_datagram_bits``); it
knows nothing about sockets, clocks or threads: the time of each frame is passed in.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from inkface.protocol import delta_datagram_bits, refresh_index

__all__ = ["RateControl", "latency_budget_s"]

IntArray = npt.NDArray[np.int_]


def latency_budget_s(fps: float) -> float:
    """The line delay RateControl keeps a frame under: max(70 ms, 0.7 frame intervals)
    (70 ms at 10, 15 and 30 fps). The rest of the 100 ms target is left for what happens
    off the line: the sender's encoding, the kernel and the receiver waking up, which on
    a busy 2-core machine come 20-70 ms late for about 1 % of the frames."""
    return max(0.07, 0.7 / fps)


class RateControl:
    """Keeps each frame's delay on a serial link of ``baud`` under ``max_latency_s``.

    The sender mirrors the link as a serial line (the receiver's side of the line is the
    same model as ``inkface.bench.linkemu``): a datagram waits for the ones before it, then
    takes bits/baud. Before a frame is sent, the smallest *deadband* is chosen such that
    the frame's datagram would arrive within ``max_latency_s``: code changes of at most
    the deadband are held at the previous frame's codes (fewer, smaller deltas). With room
    on the line the deadband is 0 and the stream is exact; after a key datagram or a
    burst of motion a few frames are coarsened until the line has caught up. When even a
    deadband of 8 code steps does not fit, the changes larger than 8 are *slew-limited*:
    each moves at most ``LIMITS[j]`` codes towards its target this frame (the last step,
    0, keeps only the refresh slot's parameter exact); when even that does not fit, the
    frame is sent as a 2-bit repeat frame (a 3-byte datagram, no refresh). The rest is not
    lost: the next frame's deltas are taken from what was sent, so a limited change
    arrives over the next frames instead of queueing behind a large datagram (on an
    800-baud line a 10 fps delta datagram is ~7 bytes = 70 ms, so one large frame would
    delay every frame after it). The encoder asks for ``latency_budget_s(fps)``: a
    datagram off the line within 0.7 frame intervals never delays the next frame.

    All 56 candidates are costed at once with numpy (``protocol.delta_datagram_bits``):
    the choice runs on the sender's real-time path, where every millisecond of CPU is a
    chance to be preempted on a busy machine.
    """

    BANDS = (0, 1, 2, 3, 4, 6, 8)  # codes; at most 8 steps (about 3 % of a range) of error
    LIMITS = (32, 16, 8, 4, 2, 1, 0)  # then: changes > 8 move at most this far per frame

    def __init__(self, baud: float, max_latency_s: float = 0.08, tag_bytes: int = 0) -> None:
        self.baud, self.max_latency_s, self.tag_bytes = baud, max_latency_s, tag_bytes
        self._line_free = -np.inf
        self.coarsened = 0
        bands = np.array(self.BANDS)
        limits = np.array((256, *self.LIMITS))
        self._bands = np.repeat(bands, limits.size)[:, None]  # (56, 1), band-major
        self._limits = np.tile(limits, bands.size)[:, None]
        self._ranks = np.add.outer(np.arange(bands.size), np.arange(limits.size)).ravel()

    def choose(
        self,
        previous: npt.NDArray[np.uint8],
        exact: npt.NDArray[np.uint8],
        now: float,
        seq: int = 0,
    ) -> tuple[npt.NDArray[np.uint8], bool]:
        """The codes to send for ``exact`` in delta datagram ``seq`` after ``previous``, and
        whether the frame carries the refresh slot (False: a 2-bit repeat frame)."""
        backlog = max(0.0, self._line_free - now)
        slot = refresh_index(seq)
        before = previous.astype(np.int_)
        options = self._candidates(before, exact.astype(np.int_), slot)
        bits = delta_datagram_bits(before, options, seq) + 8 * self.tag_bytes
        fits = np.flatnonzero(backlog + bits / self.baud <= self.max_latency_s)
        if fits.size:
            candidate, refresh = options[fits[0]].astype(np.uint8), True
        else:
            candidate, refresh = previous.copy(), False  # hold: a repeat frame
        self.coarsened += int(not np.array_equal(candidate, exact))
        return candidate, refresh

    def _candidates(self, before: IntArray, target: IntArray, slot: int | None) -> IntArray:
        """Codes between ``before`` and ``target`` (M, 10), the closest to ``target`` first
        (largest code error; ties: the less coarse). Each holds the changes of at most a
        deadband (``BANDS``) and moves the others at most a slew limit (``LIMITS``, or all
        the way), so a small residual still converges when there is a little room. The
        parameter in the refresh slot (``slot``, if the datagram has one) costs 8 bits
        whatever its value: it is always exact."""
        change = target - before
        if slot is not None:
            change[slot] = 0
        moved = np.where(np.abs(change)[None, :] > self._bands, change[None, :], 0)
        step = np.clip(moved, -self._limits, self._limits)
        errors = np.abs(change[None, :] - step).max(axis=1, initial=0)
        codes = before[None, :] + step
        if slot is not None:
            codes[:, slot] = target[slot]
        order = np.lexsort((np.arange(len(codes)), self._ranks, errors))
        return np.asarray(codes[order])

    def idle(self, now: float) -> bool:
        """Whether the line is free at ``now`` (nothing of ours still on it)."""
        return bool(self._line_free <= now)

    def sent(self, data: bytes, now: float) -> None:
        self._line_free = max(now, self._line_free) + 8 * len(data) / self.baud
