"""Outputs that survive kills (issue 22): real ``inkface render`` / ``receive`` / ``send``
processes stopped with SIGKILL and SIGTERM, and a recording to a read-only folder."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from inkface import cli
from inkface.protocol import PARTIAL_TAG, Recording, read_recording, write_recording
from inkface.receiver.sinks import open_sink

INKFACE = [sys.executable, "-m", "inkface.cli"]


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Ten minutes at 30 fps of random faces: a render of it is still running when the test
    stops it, and its frames are large (every one differs)."""
    codes = np.random.default_rng(1).integers(0, 256, (18000, 10), dtype=np.uint8)
    path = tmp_path_factory.mktemp("long") / "long.ifp"
    write_recording(path, Recording(fps=30.0, codes=codes, tracked=np.ones(18000, bool)))
    return path


@contextmanager
def _mounted(folder: Path, options: str) -> Iterator[Path]:
    """A tmpfs with ``options`` on ``folder`` (root only: skips otherwise), unmounted after."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    folder.mkdir(exist_ok=True)
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                             capture_output=True, text=True, check=False)  # fmt: skip
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def _partials(folder: Path, pid: int) -> list[str]:
    mark = f".{PARTIAL_TAG}-{pid}-"
    return sorted(name for name in os.listdir(folder) if mark in name)


def _wait_for_partials(folder: Path, proc: subprocess.Popen[str], timeout: float = 60) -> None:
    """Until ``proc`` has its partial output open (it is writing); fails if it exits."""
    deadline = time.monotonic() + timeout
    while not _partials(folder, proc.pid):
        if proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode}: {proc.communicate()[1]}")
        assert time.monotonic() < deadline, "no partial output appeared"
        time.sleep(0.05)
    time.sleep(0.3)  # a few frames into it


def _render(recording: Path, artset: Path, out: Path, *extra: str) -> list[str]:
    return [*INKFACE, "render", str(recording), "--artset", str(artset), "-o", str(out),
            "--size", "64x48", *extra]  # fmt: skip


def _frames(path: Path) -> int:
    import av

    with av.open(str(path)) as container:
        return sum(1 for _ in container.decode(video=0))


def test_render_killed_leaves_a_named_partial_that_the_next_render_removes(
    long_recording: Path, artset_path: Path, tmp_path: Path
) -> None:
    # was: an orphan .out.mp4.XXXX.tmp per killed run, for good
    out = tmp_path / "out.mp4"
    proc = subprocess.Popen(_render(long_recording, artset_path, out), stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    _wait_for_partials(tmp_path, proc)
    proc.kill()
    proc.wait(timeout=20)
    left = os.listdir(tmp_path)
    assert left and sorted(left) == _partials(tmp_path, proc.pid)  # named with its pid
    assert all(name.startswith(f".out.mp4.{PARTIAL_TAG}-") for name in left)
    again = subprocess.run(_render(long_recording, artset_path, out, "--frames", "3"),
                           capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert os.listdir(tmp_path) == ["out.mp4"] and _frames(out) == 3


def test_render_stopped_with_sigterm_removes_its_partial_and_keeps_the_old_output(
    long_recording: Path, artset_path: Path, tmp_path: Path
) -> None:
    # was: no handler: SIGTERM killed render on the spot, leaving its temp file
    out = tmp_path / "out.mp4"
    out.write_bytes(b"the previous video")
    proc = subprocess.Popen(_render(long_recording, artset_path, out), stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    _wait_for_partials(tmp_path, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and err.endswith("inkface: interrupted\n"), err
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == ["out.mp4"] and out.read_bytes() == b"the previous video"


def test_render_on_a_full_disk_keeps_a_playable_video_and_says_so(
    long_recording: Path, artset_path: Path, tmp_path: Path
) -> None:
    # was: "inkface: error: writing video ... failed: [Errno 28] No space left on device:
    # '.../.out.mp4.XXXX.tmp'" and nothing kept
    with _mounted(tmp_path / "small", "size=512k") as small:
        out = small / "out.mp4"
        command = _render(long_recording, artset_path, out, "--size", "320x240")
        result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
        err = result.stderr
        assert result.returncode == 2 and err.count("\n") == 1, err
        head = f"inkface: error: No space left on device writing video {out}: it was closed"
        assert err.startswith(head) and err.endswith("frames), playable\n"), err
        assert os.listdir(small) == ["out.mp4"]
        frames = int(err.rsplit("(", 1)[1].split()[0])
        assert _frames(out) == frames > 0


def test_receive_on_a_full_disk_keeps_a_playable_video_and_says_so(
    long_recording: Path, artset_path: Path, tmp_path: Path
) -> None:
    # the live path: the video sink behind the receiver's writer thread (ClockedSink);
    # was: the receiver exited and its mp4 of everything so far was deleted
    with _mounted(tmp_path / "small", "size=512k") as small:
        out = small / "live.mp4"
        receive = subprocess.Popen(
            [*INKFACE, "receive", "--listen", "127.0.0.1:0", "--artset", str(artset_path),
             "--sink", str(out), "--size", "320x240", "--no-status", "--idle-exit", "5"],
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert receive.stderr is not None
        banner = receive.stderr.readline()
        assert banner.startswith("inkface receive: listening on 127.0.0.1:"), banner
        to = banner.rsplit(" ", 1)[1].strip()
        play = subprocess.Popen([*INKFACE, "play", str(long_recording), "--to", to],
                                stderr=subprocess.DEVNULL)  # fmt: skip
        try:
            err = receive.communicate(timeout=60)[1]
        finally:
            play.kill()
            play.wait()
        assert receive.returncode == 2 and err.count("\n") == 1, err
        head = f"inkface: error: No space left on device writing video {out}: it was closed"
        assert err.startswith(head) and err.endswith("frames), playable\n"), err
        assert os.listdir(small) == ["live.mp4"]
        assert _frames(out) == int(err.rsplit("(", 1)[1].split()[0]) > 0


def test_receive_killed_leaves_a_named_partial_that_the_next_sink_removes(
    artset_path: Path, tmp_path: Path
) -> None:
    out = tmp_path / "live.mp4"
    proc = subprocess.Popen(
        [*INKFACE, "receive", "--listen", "127.0.0.1:0", "--artset", str(artset_path),
         "--sink", str(out), "--size", "64x48", "--no-status"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    _wait_for_partials(tmp_path, proc)
    proc.kill()
    proc.wait(timeout=20)
    left = _partials(tmp_path, proc.pid)
    assert left and sorted(os.listdir(tmp_path)) == left
    open_sink(out, (64, 48), 30.0).abort()  # what the next receive (or render) of it does
    assert os.listdir(tmp_path) == []


def test_track_stopped_with_sigterm_writes_what_was_tracked(
    short_video: Path, tmp_path: Path
) -> None:
    # was: no handler: SIGTERM killed track on the spot, leaving the overlay's temp file
    out = tmp_path / "out"
    out.mkdir()
    record, overlay = out / "t.ifp", out / "o.mp4"
    proc = subprocess.Popen(
        [*INKFACE, "track", str(short_video), "-o", str(record), "--overlay", str(overlay)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while not os.listdir(out) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)  # the overlay's temporary file: tracking starts
    time.sleep(0.4)
    proc.send_signal(signal.SIGTERM)
    text, err = proc.communicate(timeout=30)
    if proc.returncode == 0 and "interrupted" not in err:
        pytest.skip("tracking the clip was done before the signal came")
    assert proc.returncode == 0, err
    assert "interrupted after" in err and "Traceback" not in err
    frames = len(read_recording(record))
    assert 0 < frames < 75 and text.startswith(f"{record}: {frames} frames")
    assert sorted(os.listdir(out)) == ["o.mp4", "t.ifp"]
    assert _frames(overlay) in (frames - 1, frames)  # the signal may fall between the two


def test_send_record_killed_keeps_what_was_sent_but_the_last_moments(
    short_video: Path, tmp_path: Path
) -> None:
    # was: the recording was written only at exit, so a SIGKILL left nothing
    record = tmp_path / "sent.ifp"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        sink.settimeout(30)
        to = f"127.0.0.1:{sink.getsockname()[1]}"
        proc = subprocess.Popen(
            [*INKFACE, "send", str(short_video), "--to", to, "--record", str(record)],
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            sink.recv(100)  # streaming has begun
            time.sleep(1.5)  # ~45 frames sent at 30 fps
        finally:
            proc.kill()
            proc.wait(timeout=20)
    recording = read_recording(record)
    assert recording.truncated and recording.fps == 30
    assert 15 <= len(recording) < 75  # all but the last flush interval (0.5 s), under load
    assert os.listdir(tmp_path) == ["sent.ifp"]


@pytest.fixture()
def read_only_folder(tmp_path: Path) -> Iterator[Path]:
    """A folder nobody may write: a read-only tmpfs as root, mode 555 otherwise."""
    folder = tmp_path / "ro"
    if os.geteuid() == 0:
        with _mounted(folder, "ro,size=64k"):
            yield folder
        return
    folder.mkdir()
    folder.chmod(0o555)
    yield folder
    folder.chmod(0o755)


def test_send_record_to_a_read_only_folder_fails_at_start(
    read_only_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: the whole session ran, then "Read-only file system" at exit; here the source is
    # missing, so only a check made before the source is opened can name the recording
    record = read_only_folder / "r.ifp"
    missing = tmp_path / "missing.mp4"
    argv = ["send", str(missing), "--to", "127.0.0.1:9", "--record", str(record)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err == (
        f"inkface: error: cannot write recording {record}: folder {read_only_folder} "
        "is not writable\n"
    )
