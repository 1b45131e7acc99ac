"""Sender and receiver on two "machines": two network namespaces joined by a veth pair.

Needs root and iproute2 (``ip netns``, ``ip link``); skipped, with the reason, where either
is missing or the kernel refuses. The namespaces, the veth pair and their addresses are
made here, named after this process, and removed at the end.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytestmark = pytest.mark.netns


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20, check=False)


@pytest.fixture()
def two_hosts() -> Iterator[tuple[str, str, str, str]]:
    """(namespace A, namespace B, address of A, address of B)."""
    if os.geteuid() != 0:
        pytest.skip("needs root to make network namespaces")
    if shutil.which("ip") is None:
        pytest.skip("iproute2 ('ip') is not installed")
    tag = f"{os.getpid() % 100000}"
    a, b = f"ifa{tag}", f"ifb{tag}"
    va, vb = f"ifva{tag}", f"ifvb{tag}"
    net = f"10.{200 + os.getpid() % 50}.{os.getpid() % 250}"
    addr_a, addr_b = f"{net}.1", f"{net}.2"
    made: list[str] = []
    try:
        for ns in (a, b):
            result = _ip("netns", "add", ns)
            if result.returncode != 0:
                pytest.skip(f"the kernel refused a network namespace: {result.stderr.strip()}")
            made.append(ns)
        steps = [
            ("link", "add", va, "type", "veth", "peer", "name", vb),
            ("link", "set", va, "netns", a),
            ("link", "set", vb, "netns", b),
            ("-n", a, "addr", "add", f"{addr_a}/24", "dev", va),
            ("-n", b, "addr", "add", f"{addr_b}/24", "dev", vb),
            ("-n", a, "link", "set", va, "up"),
            ("-n", b, "link", "set", vb, "up"),
            ("-n", a, "link", "set", "lo", "up"),
            ("-n", b, "link", "set", "lo", "up"),
        ]
        for step in steps:
            result = _ip(*step)
            if result.returncode != 0:
                pytest.skip(f"the kernel refused 'ip {' '.join(step)}': {result.stderr.strip()}")
        yield a, b, addr_a, addr_b
    finally:
        for ns in made:
            _ip("netns", "del", ns)
        _ip("link", "del", va)  # gone with its namespace already, normally


def _inkface(ns: str, *args: str) -> list[str]:
    return ["ip", "netns", "exec", ns, sys.executable, "-m", "inkface.cli", *args]


def test_sender_and_receiver_in_two_namespaces(
    two_hosts: tuple[str, str, str, str],
    short_video: Path,
    artset_path: Path,
    tmp_path: Path,
    system_cache: Path,
) -> None:
    a, b, addr_a, addr_b = two_hosts
    stats, out = tmp_path / "stats.json", tmp_path / "cartoon.mp4"
    receiver = subprocess.Popen(
        _inkface(
            b,
            "receive",
            "--listen",
            f"{addr_b}:5005",
            "--artset",
            str(artset_path),
            "--sink",
            str(out),
            "--size",
            "160x120",
            "--duration",
            "30",
            "--idle-exit",
            "0.5",
            "--stats-json",
            str(stats),
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 30
        while not stats.exists() and time.monotonic() < deadline and receiver.poll() is None:
            time.sleep(0.1)
        assert stats.exists(), receiver.stderr.read() if receiver.stderr else ""
        sender = subprocess.run(
            _inkface(a, "send", str(short_video), "--to", f"{addr_b}:5005"),
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert sender.returncode == 0, sender.stderr
        _, err = receiver.communicate(timeout=30)
    finally:
        if receiver.poll() is None:
            receiver.kill()
            receiver.wait()
    assert receiver.returncode == 0, err
    figures = json.loads(stats.read_text())
    assert figures["frames_decoded"] == 75 and figures["lost"] == 0
    assert figures["peer"].startswith(f"{addr_a}:")  # it came from the other namespace
    assert out.is_file() and out.stat().st_size > 1000
