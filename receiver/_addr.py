"""Command-line address and key-file parsing shared by send, receive, play and the benches.

This file knows the HOST:PORT and key-file syntax; it knows nothing about sockets.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["host_port", "peer", "read_key"]


def host_port(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[v6]:PORT`` not supported: IPv4 / names only)."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT (e.g. 127.0.0.1:5005)")
    return host, int(port)


def peer(text: str) -> tuple[str, int | None]:
    """``HOST`` or ``HOST:PORT``."""
    if ":" in text:
        return host_port(text)
    if not text:
        raise argparse.ArgumentTypeError("empty peer")
    return text, None


def read_key(path: Path | None) -> bytes | None:
    """The pre-shared key in a key file (``protocol._auth.load_key`` rules)."""
    if path is None:
        return None
    from protocol import read_input
    from protocol._auth import load_key

    return load_key(read_input(path, "key file"))
