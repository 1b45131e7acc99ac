"""Command-line address and key-file parsing shared by send, receive, play and the benches.

This file knows the HOST:PORT and key-file syntax and name lookup; it opens no sockets.
"""

from __future__ import annotations

import argparse
import socket
from pathlib import Path

from inkface.protocol import InkfaceError

__all__ = ["AddressError", "host_port", "peer", "read_key", "resolve", "show"]


class AddressError(InkfaceError):
    """A command-line address that does not resolve (names the option and the host)."""


def show(address: tuple[str, int]) -> str:
    """``host:port``, or ``[v6]:port``."""
    host, port = address
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def resolve(
    address: tuple[str, int], option: str, family: int = socket.AF_UNSPEC
) -> tuple[socket.AddressFamily, tuple[str, int]]:
    """(family, (numeric host, port)) of ``address``; AddressError naming ``option`` if not.

    ``family`` restricts the lookup (``socket.AF_INET`` for a socket that is IPv4 only).
    """
    host, port = address
    try:
        infos = socket.getaddrinfo(host, port, family, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as error:
        reason = getattr(error, "strerror", None) or error
        raise AddressError(f"{option} {show(address)}: cannot resolve {host}: {reason}") from None
    found, _, _, _, sockaddr = infos[0]
    return found, (str(sockaddr[0]), int(sockaddr[1]))


def host_port(text: str) -> tuple[str, int]:
    """``HOST:PORT`` or ``[v6]:PORT`` -> (host, port), port 0..65535; argparse type.

    The one address parser of every command (send, receive, play, bridge, the benches).
    """
    host, sep, port = text.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif ":" in host:
        host = ""  # a bare IPv6 address: the port is ambiguous without brackets
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not HOST:PORT or [IPv6]:PORT with port 0..65535 (e.g. 127.0.0.1:5005)"
        )
    return host, int(port)


def peer(text: str) -> tuple[str, int | None]:
    """``HOST``, ``HOST:PORT`` or ``[v6]:PORT``."""
    if ":" in text:
        return host_port(text)
    if not text:
        raise argparse.ArgumentTypeError("empty peer")
    return text, None


def read_key(path: Path | None) -> bytes | None:
    """The pre-shared key in a key file (``protocol.load_key`` rules).

    Read through ``protocol.read_input`` with KEY_FILE_LIMIT: a device, a FIFO or a larger
    file is refused with one line naming the file.
    """
    if path is None:
        return None
    from inkface.protocol import KEY_FILE_LIMIT, InkfaceError, load_key, read_input

    data = read_input(path, "key file", limit=KEY_FILE_LIMIT)
    try:
        return load_key(data)
    except InkfaceError as error:
        raise type(error)(f"key file {path}: {error}") from None
