"""Sessions: frames -> datagrams (SenderSession) and datagrams -> events (ReceiverSession).

The front door of _sender.py and _receiver.py (sequencing, key datagrams, loss,
reordering, duplicates, restarts); neither knows sockets or clocks: ``now`` (seconds,
the same clock on both sides for the latency estimate) is passed in.
docs/protocol.md section 4.
"""

from __future__ import annotations

from ._receiver import (
    BodyDecoder,
    ReceiverCounters,
    ReceiverSession,
    ReceiverSessionConfig,
    Verifier,
)
from ._sender import (
    Authenticator,
    SenderCounters,
    SenderSession,
    SenderSessionConfig,
)

__all__ = [
    "Authenticator",
    "BodyDecoder",
    "ReceiverSessionConfig",
    "ReceiverCounters",
    "ReceiverSession",
    "SenderSessionConfig",
    "SenderCounters",
    "SenderSession",
    "Verifier",
]
