"""The one error family for anything that came from outside the program.

This file knows error types; it knows nothing about what raises them.
"""

from __future__ import annotations

__all__ = ["InkfaceError", "ProtocolError"]


class InkfaceError(Exception):
    """Base of every error caused by outside input (files, datagrams, art, video, flags).

    The CLI turns one of these into a one-line message and a non-zero exit code;
    anything else escaping a decoder or loader is a bug.
    """


class ProtocolError(InkfaceError, ValueError):
    """A datagram, recording or parameter value broke the wire or file format.

    The message names the field, the value and the limit, e.g.
    ``"datagram is 9 bytes, the shortest frame is 11"``.
    """
