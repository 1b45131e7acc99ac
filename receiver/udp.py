"""The receiver's UDP socket: binding, kernel arrival stamps, the receive buffer, reading in
batches into preallocated buffers, and a kernel socket filter for floods.

This file knows the socket API and classic BPF (Linux ``SO_ATTACH_FILTER``); it knows
nothing about sessions or who may send: ``NetworkInput`` (``receiver/_inputs.py``) says
which sources and which first header bits to let through.
"""

from __future__ import annotations

import contextlib
import ctypes
import ipaddress
import socket
import struct
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "BATCH",
    "FilterSpec",
    "attach_filter",
    "bound_socket",
    "detach_filter",
    "enable_timestamps",
    "filter_program",
    "kernel_stamp",
    "receive_batch",
    "set_receive_buffer",
]

BATCH = 16
"""Datagrams read per batch (and per hold of the input lock)."""
_MAX_DATAGRAM = 2048  # larger datagrams are truncated (none of ours is over 100 bytes)
SO_TIMESTAMPNS = 35  # Linux <asm-generic/socket.h>; the cmsg type is the same number
_TIMESPEC = struct.Struct("@qq")
_SO_ATTACH_FILTER, _SO_DETACH_FILTER = 26, 27


def bound_socket(listen: tuple[str, int]) -> socket.socket:
    """A UDP socket bound to ``listen``, of its address family (IPv4 or IPv6)."""
    family, _, _, _, sockaddr = socket.getaddrinfo(
        listen[0], listen[1], socket.AF_UNSPEC, socket.SOCK_DGRAM
    )[0]
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.bind(sockaddr)
    except OSError:
        sock.close()
        raise
    return sock


def enable_timestamps(sock: socket.socket) -> bool:
    """Ask the kernel to stamp each datagram with its arrival time (Linux); False if not."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


def set_receive_buffer(sock: socket.socket, size: int | None) -> int:
    """Ask for a receive buffer of ``size`` bytes (None: keep the kernel's default);
    what the kernel granted (Linux reports twice the usable size, capped by rmem_max)."""
    if size is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
    return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


def kernel_stamp(ancillary: list[Any]) -> float | None:
    """The kernel's arrival stamp (Unix seconds) in a datagram's ancillary data, if any."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= 16:
            seconds, nanos = _TIMESPEC.unpack_from(data)
            return float(seconds + nanos * 1e-9)
    return None


class Buffers:
    """``BATCH`` preallocated receive buffers, reused for every batch."""

    def __init__(self) -> None:
        self.slots = [[bytearray(_MAX_DATAGRAM)] for _ in range(BATCH)]
        self.views = [memoryview(slot[0]) for slot in self.slots]


Received = tuple[memoryview, Any, list[Any]]
"""(payload view into a reused buffer, source address, ancillary data)."""


def receive_batch(sock: socket.socket, buffers: Buffers, stamped: bool) -> list[Received]:
    """Up to ``BATCH`` waiting datagrams, read with ``recvmsg_into`` into ``buffers`` (the
    views are valid until the next batch): one system call each, no allocation for the
    payload, so a datagram that is refused costs little more than the call."""
    batch: list[Received] = []
    receive = sock.recvmsg_into
    ancillary_size = 64 if stamped else 0
    for slot, view in zip(buffers.slots, buffers.views, strict=True):
        try:
            size, ancillary, _, addr = receive(slot, ancillary_size)
        except (BlockingIOError, InterruptedError):
            break
        except OSError:  # e.g. ICMP errors queued on the socket; not ours to stop on
            break
        batch.append((view[:size], addr, ancillary))
    return batch


# ---------------------------------------------------------------- the kernel filter


@dataclass(frozen=True, slots=True)
class FilterSpec:
    """What a kernel socket filter lets through: datagrams from none of ``deny``, from one
    of ``sources`` (any source when empty), whose first payload byte matches
    ``first_byte`` (mask, value), at least ``min_payload`` bytes long. Everything else is
    dropped before it is queued: the flood costs its sender's CPU, not the receiver's,
    and never fills the buffer. (A port None: any port of that host.)"""

    sources: tuple[tuple[str, int | None], ...] = ()
    first_byte: tuple[int, int] | None = None
    min_payload: int = 0
    deny: tuple[tuple[str, int | None], ...] = ()


# classic BPF (linux/filter.h)
_LD_W_ABS, _LD_H_ABS, _LD_B_ABS = 0x20, 0x28, 0x30
_JEQ_K, _JGE_K, _JA = 0x15, 0x35, 0x05
_AND_K, _RSH_K, _RET_K = 0x54, 0x74, 0x06
_NET = -0x100000  # SKF_NET_OFF: offsets from the network header
# a UDP socket's filter sees the UDP header at offset 0: source port 0, length 4, data 8
_UDP_SRC_PORT, _UDP_LENGTH, _PAYLOAD = 0, 4, 8


def filter_program(spec: FilterSpec, family: int) -> list[tuple[int, int, int, int]]:
    """The classic BPF program for ``spec`` on a socket of ``family``: (code, jt, jf, k)."""
    program: list[tuple[int, int | str, int | str, int | str]] = []
    for index, (host, port) in enumerate(spec.deny):  # a match: dropped
        program += _labelled(_source_block(host, port, family, "drop"), f"deny{index}")
    program.append((0, 0, 0, f"label:deny{len(spec.deny)}"))
    if spec.sources:
        for index, (host, port) in enumerate(spec.sources):  # a match: on to the header
            program += _labelled(_source_block(host, port, family, "header"), f"source{index}")
        program += [(0, 0, 0, f"label:source{len(spec.sources)}"), (_RET_K, 0, 0, 0)]
    program.append((0, 0, 0, "label:header"))
    if spec.min_payload:
        program += [
            (_LD_H_ABS, 0, 0, _UDP_LENGTH),
            (_JGE_K, 0, "drop", 8 + spec.min_payload),
        ]
    if spec.first_byte is not None:
        mask, value = spec.first_byte
        program += [(_LD_B_ABS, 0, 0, _PAYLOAD), (_AND_K, 0, 0, mask), (_JEQ_K, 0, "drop", value)]
    program += [(_RET_K, 0, 0, 0xFFFF), (0, 0, 0, "label:drop"), (_RET_K, 0, 0, 0)]
    return _assemble(program)


def _labelled(
    block: list[tuple[int, int | str, int | str, int | str]], name: str
) -> list[tuple[int, int | str, int | str, int | str]]:
    """``block`` under label ``name`` (e.g. "source2"), its "next" the one after it."""
    prefix, index = name.rstrip("0123456789"), int(name.lstrip("abcdefghijklmnopqrstuvwxyz"))
    nxt = f"{prefix}{index + 1}"
    out: list[tuple[int, int | str, int | str, int | str]] = [(0, 0, 0, f"label:{name}")]
    for code, jt, jf, k in block:
        out.append((code, nxt if jt == "next" else jt, nxt if jf == "next" else jf, k))
    return out


def _source_block(
    host: str, port: int | None, family: int, match: str
) -> list[tuple[int, int | str, int | str, int | str]]:
    """Jump to ``match`` if the datagram comes from (host, port), else to "next"."""
    address = ipaddress.ip_address(host)
    mapped = getattr(address, "ipv4_mapped", None)
    block: list[tuple[int, int | str, int | str, int | str]] = []
    if family == socket.AF_INET6:  # a dual-stack socket sees IPv4 datagrams as well
        version = 4 if (address.version == 4 or mapped is not None) else 6
        block += [(_LD_B_ABS, 0, 0, _NET), (_RSH_K, 0, 0, 4), (_JEQ_K, 0, "next", version)]
    if address.version == 6 and mapped is None:
        words = struct.unpack("!4I", address.packed)
        for i, word in enumerate(words):
            block += [(_LD_W_ABS, 0, 0, _NET + 8 + 4 * i), (_JEQ_K, 0, "next", word)]
    else:
        (word,) = struct.unpack("!I", (mapped or address).packed)
        block += [(_LD_W_ABS, 0, 0, _NET + 12), (_JEQ_K, 0, "next", word)]
    if port is not None:
        block += [(_LD_H_ABS, 0, 0, _UDP_SRC_PORT), (_JEQ_K, 0, "next", port)]
    block.append((_JA, 0, 0, match))
    return block


def _assemble(
    program: Sequence[tuple[int, int | str, int | str, int | str]],
) -> list[tuple[int, int, int, int]]:
    """Resolve "label:x" pseudo-instructions and jumps to labels into relative offsets."""
    labels: dict[str, int] = {}
    code: list[tuple[int, int | str, int | str, int | str]] = []
    for instruction in program:
        target = instruction[3]
        if isinstance(target, str) and target.startswith("label:"):
            labels[target[6:]] = len(code)
        else:
            code.append(instruction)

    def offset(target: int | str, at: int) -> int:
        if isinstance(target, int):
            return target
        jump = labels[target] - at - 1
        if jump < 0:
            raise ValueError(f"backward jump to {target}")
        return jump

    out: list[tuple[int, int, int, int]] = []
    for at, (op, jt, jf, k) in enumerate(code):
        if op == _JA:
            out.append((op, 0, 0, offset(k, at)))
            continue
        jt_off, jf_off = offset(jt, at), offset(jf, at)
        if jt_off > 255 or jf_off > 255:
            raise ValueError("socket filter too long for a conditional jump")
        out.append((op, jt_off, jf_off, int(k) & 0xFFFFFFFF))
    return out


def attach_filter(sock: socket.socket, spec: FilterSpec) -> bool:
    """Install ``spec`` as the socket's kernel filter (Linux); False where that can't be."""
    if not sys.platform.startswith("linux"):
        return False
    program = filter_program(spec, sock.family)
    raw = b"".join(struct.pack("HBBI", *op) for op in program)
    buffer = ctypes.create_string_buffer(raw, len(raw))
    fprog = struct.pack("HL", len(program), ctypes.addressof(buffer))
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_ATTACH_FILTER, fprog)
    except OSError:
        return False
    return True  # the kernel copied the program: ``buffer`` may go


def detach_filter(sock: socket.socket) -> None:
    with contextlib.suppress(OSError):  # none attached
        sock.setsockopt(socket.SOL_SOCKET, _SO_DETACH_FILTER, 0)
