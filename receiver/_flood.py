"""Flood mode for the receiver's socket: when datagrams come far faster than any sender
sends, a kernel filter keeps everything but the expected sources out of the socket.

This file knows when a flood starts and ends (counts per frame period, a probe now and
then) and installs the filter it is given; which sources and header bits the filter
lets through is ``NetworkInput``'s to say (``receiver/_inputs.py``).
"""

from __future__ import annotations

import socket
from dataclasses import dataclass

from inkface.receiver.udp import FilterSpec, attach_filter, detach_filter

__all__ = ["FloodConfig", "FloodGuard"]


@dataclass(frozen=True, slots=True)
class FloodConfig:
    threshold: int = 200
    """Datagrams read in one frame period that make a flood (6,000/s at 30 fps; a real
    stream sends at most 30 a second, a few more in a burst)."""
    probe_s: float = 5.0
    """In a flood, how often the filter is lifted to see whether it is over (for at most
    one frame period, and only until ``threshold`` datagrams came again)."""


class FloodGuard:
    """Decides when the kernel filter is on and keeps the installed one up to date.

    ``read(n, now)`` after every batch, ``window(now, exhausted)`` at the end of each
    frame period (``exhausted``: the input thread used its whole CPU budget in it),
    ``apply(spec)`` with the filter wanted now (None: no filter). Where the kernel can't
    filter (not Linux) ``apply`` does nothing and the CPU budget alone bounds the cost.
    """

    def __init__(self, sock: socket.socket, config: FloodConfig | None = None) -> None:
        self.sock = sock
        self.config = config if config is not None else FloodConfig()
        self.flooded = False
        self.floods = 0
        """How many floods were seen (each engaged the filter)."""
        self.filtered_s = 0.0
        """Seconds with the kernel filter installed."""
        self.supported = True
        self._probing = False
        self._since = 0.0  # when the flood began, or the last probe
        self._count = 0
        self._installed: FilterSpec | None = None
        self._installed_at = 0.0

    @property
    def filtering(self) -> bool:
        """Whether the filter should be on now (a flood, and not probing)."""
        return self.flooded and not self._probing

    @property
    def installed(self) -> FilterSpec | None:
        return self._installed

    def read(self, count: int, now: float) -> bool:
        """``count`` more datagrams were read; True if that just started (or confirmed) a flood."""
        self._count += count
        if self._count < self.config.threshold or (self.flooded and not self._probing):
            return False
        if not self.flooded:
            self.flooded, self.floods = True, self.floods + 1
        self._probing = False
        self._since = now
        return True

    def window(self, now: float, exhausted: bool) -> None:
        """A frame period ended."""
        if exhausted and not self.flooded:
            self.flooded, self.floods, self._since = True, self.floods + 1, now
        elif self._probing:  # a whole period unfiltered without a flood: it is over
            self.flooded = self._probing = False
        elif self.flooded and now - self._since >= self.config.probe_s:
            self._probing, self._since = True, now
        self._count = 0

    def apply(self, spec: FilterSpec | None, now: float) -> None:
        """Install ``spec`` (None: remove the filter) unless it is what is installed."""
        if spec == self._installed or not self.supported:
            return
        if self._installed is not None:
            self.filtered_s += now - self._installed_at
        if spec is None:
            detach_filter(self.sock)
        else:
            try:
                attached = attach_filter(self.sock, spec)
            except ValueError:  # a program too long to assemble (hundreds of peers)
                attached = False
            if not attached:
                self.supported = False
                return
        self._installed, self._installed_at = spec, now

    def seconds(self, now: float) -> float:
        """Seconds filtered so far, the current stretch included."""
        current = now - self._installed_at if self._installed is not None else 0.0
        return self.filtered_s + current
