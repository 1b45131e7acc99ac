"""Rooms through real nats-server processes: three participants in one grid; a 3-node
cluster that loses a node mid-stream (its clients reconnect, the streams resume)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("nats")

from inkface.protocol import read_recording  # noqa: E402
from inkface.receiver.room import RoomDaemon, RoomReceiverConfig  # noqa: E402
from inkface.rooms import EmbeddedServer, ServerConfig, find_server_binary, free_port  # noqa: E402

try:
    find_server_binary()
except Exception:  # noqa: BLE001
    pytest.skip("no nats-server binary", allow_module_level=True)

REC = Path(__file__).parents[1] / "data" / "protocol" / "rec_small.ifp"


class Frames:
    """A sink that keeps the last frame and counts them."""

    def __init__(self) -> None:
        self.count, self.last = 0, None

    def write(self, frame: object) -> None:
        self.count += 1
        self.last = frame


def _long_recording(tmp_path: Path, seconds: float) -> Path:
    from inkface.protocol import Recording, write_recording

    rec = read_recording(REC)
    repeat = max(1, int(seconds * rec.fps / len(rec)) + 1)
    import numpy as np

    long = Recording(rec.fps, np.tile(rec.codes, (repeat, 1)), np.tile(rec.tracked, repeat))
    path = tmp_path / "long.ifp"
    write_recording(path, long)
    return path


def _play(path: Path, url: str, name: str, *extra: str) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "inkface", "play", str(path), "--room", "r1"]
    return subprocess.Popen([*command, "--server", url, "--name", name, *extra])


def _receiver(urls: list[str], seconds: float) -> tuple[RoomDaemon, Frames, threading.Thread]:
    sink = Frames()
    config = RoomReceiverConfig(
        room="r1", servers=tuple(urls), sink="null", size=(320, 240), duration_s=seconds
    )
    daemon = RoomDaemon(config, sink=sink)
    thread = threading.Thread(target=daemon.run, daemon=True)
    thread.start()
    return daemon, sink, thread


@pytest.fixture(scope="module")
def carol_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """8 s of the sample face (not the cache's sample: CI may not have rendered it yet)."""
    from inkface import sample_video

    path = tmp_path_factory.mktemp("room-video") / "carol.mp4"
    return sample_video.write_sample_video(path, seconds=8.0)


def test_three_participants_in_one_grid(tmp_path: Path, carol_video: Path) -> None:
    """Two ``play`` and one ``send`` on a video, through the embedded server, all three in
    the grid at once. Waits on what happens, not on the clock: the sender (the slowest to
    start: OpenCV, the tracker) goes first, the players when its face is shown; a
    generous limit only stops a run that never gets there."""
    rec = _long_recording(tmp_path, 30.0)
    with EmbeddedServer(ServerConfig(listen=("127.0.0.1", 0))) as server:
        daemon, sink, thread = _receiver([server.url], 120.0)
        sender = subprocess.Popen(
            [sys.executable, "-m", "inkface", "send", str(carol_video), "--room", "r1"]
            + ["--server", server.url, "--name", "carol"]
        )
        players: list[subprocess.Popen[bytes]] = []
        seen: set[str] = set()
        together = False
        deadline = time.monotonic() + 90.0
        try:
            while time.monotonic() < deadline and sender.poll() is None and not together:
                shown = set(daemon.input.roster.shown)
                seen |= shown
                if "carol" in shown and not players:
                    players = [
                        _play(rec, server.url, "alice"),
                        _play(rec, server.url, "bob", "--artset", "blue"),
                    ]
                together = shown >= {"alice", "bob", "carol"}
                time.sleep(0.05)
        finally:
            for proc in (*players, sender):
                proc.terminate()
                proc.wait(timeout=30)
            daemon.stop()
            thread.join(10)
    figures = daemon.snapshot()["participants"]
    assert together, (seen, figures)
    assert set(figures) == {"alice", "bob", "carol"}
    assert all(f["frames_decoded"] > 0 for f in figures.values())
    assert figures["bob"]["artset"] == "blue"
    assert sink.count > 0


@pytest.mark.slow
def test_cluster_loses_a_node_and_streams_resume(tmp_path: Path) -> None:
    ports = [free_port() for _ in range(3)]
    routes = tuple(f"nats-route://127.0.0.1:{p}" for p in ports)
    nodes = [
        EmbeddedServer(
            ServerConfig(
                listen=("127.0.0.1", 0),
                cluster="c",
                cluster_listen=("127.0.0.1", port),
                routes=tuple(r for r in routes if not r.endswith(str(port))),
                server_name=f"n{i}",
            )
        )
        for i, port in enumerate(ports)
    ]
    try:
        time.sleep(1.5)  # routes up
        rec = _long_recording(tmp_path, 10.0)
        daemon, sink, thread = _receiver([nodes[0].url], 14.0)
        players = [_play(rec, nodes[1].url, "alice"), _play(rec, nodes[2].url, "bob")]
        time.sleep(4.0)
        before = {n: f["frames_decoded"] for n, f in daemon.input.figures().items()}
        nodes[1].kill()  # alice's node
        killed = time.monotonic()
        resumed = None
        while time.monotonic() - killed < 5.0:
            alice = daemon.input.figures().get("alice", {}).get("frames_decoded", 0)
            if alice > before.get("alice", 0) + 3:
                resumed = time.monotonic() - killed
                break
            time.sleep(0.05)
        for proc in players:
            proc.wait(timeout=30)
        daemon.stop()
        thread.join(10)
    finally:
        for node in nodes:
            node.stop()
    assert before.get("alice", 0) > 0 and before.get("bob", 0) > 0
    assert resumed is not None and resumed <= 2.0, resumed
    assert sink.count > 0  # the grid kept rendering through the gap (a hold, no crash)


def test_the_grid_is_drawn_over_the_background_given() -> None:
    """``receive --room --background``: the empty room is the background colour."""
    sink = Frames()
    with EmbeddedServer(ServerConfig(listen=("127.0.0.1", 0))) as server:
        config = RoomReceiverConfig(
            room="r1",
            servers=(server.url,),
            sink="null",
            size=(64, 48),
            frames=2,
            background=(200, 10, 0),
            follow_head="off",
        )
        RoomDaemon(config, sink=sink).run()
    assert sink.count == 2
    assert sink.last is not None
    assert (sink.last == (200, 10, 0)).all()  # type: ignore[attr-defined]


def test_a_participant_who_left_keeps_its_decode_span(tmp_path: Path) -> None:
    """The benchmark's window needs each face's first and last decoded frame, also after
    its leave removed it from the grid."""
    with EmbeddedServer(ServerConfig(listen=("127.0.0.1", 0))) as server:
        daemon, _, thread = _receiver([server.url], 60.0)
        try:
            player = _play(REC, server.url, "alice")
            player.wait(timeout=30)
            deadline = time.monotonic() + 10.0
            while daemon.input.leaves == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
        finally:
            daemon.stop()
            thread.join(10)
    spans = daemon.input.decode_spans()
    assert daemon.input.leaves == 1
    first, last = spans["alice"]
    assert first <= last
