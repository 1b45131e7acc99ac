"""File sinks under faults (issue 22): a full disk, the file size limit, a failed open,
and the partial files a killed run leaves. The disk is a real 2 MiB tmpfs (as root)."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from inkface.protocol import _partial
from inkface.receiver.clocked_sink import ClockedSink
from inkface.receiver.sinks import SinkError, SinkFull, VideoSink, open_sink

SIZE = (320, 240)  # noise at this size: about 100 KiB a frame, a 2 MiB disk fills in ~20
FPS = 30.0


@pytest.fixture()
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2 MiB tmpfs mounted for the test (root only), unmounted after it."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs to fill needs root")
    folder = tmp_path / "small"
    folder.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def _noise(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (SIZE[1], SIZE[0], 3), dtype=np.uint8)


def _fill(sink: object, limit: int = 400) -> tuple[SinkError, int]:
    """Write noise frames until the sink fails; its error and the frames it took."""
    for i in range(limit):
        try:
            sink.write(_noise(i))  # type: ignore[attr-defined]
        except SinkError as error:
            return error, i
    raise AssertionError(f"{sink} took {limit} frames of noise on a 2 MiB disk")


def _decoded(path: Path) -> int:
    import av

    with av.open(str(path)) as container:
        return sum(1 for _ in container.decode(video=0))


def _one_line_naming(error: BaseException, path: Path) -> str:
    text = str(error)
    assert "\n" not in text and str(path) in text, text
    assert _partial.PARTIAL_TAG not in text and ".tmp" not in text, text
    return text


@pytest.mark.parametrize("name", ["out.mp4", "out.webm"])
def test_a_full_disk_closes_the_video_playable_under_its_name(small_disk: Path, name: str) -> None:
    # was: the frames so far deleted with the temp file, whose name was in the error
    out = small_disk / name
    error, _ = _fill(open_sink(out, SIZE, FPS))
    assert isinstance(error, SinkFull) and error.path == out and error.frames > 0
    text = _one_line_naming(error, out)
    assert text.startswith(f"No space left on device writing video {out}: it was closed")
    assert f"({error.frames} frames), playable" in text
    assert sorted(os.listdir(small_disk)) == [name]  # no partial file, no reserve left
    assert _decoded(out) == error.frames


def test_a_full_disk_behind_the_live_writer_thread_keeps_the_video(small_disk: Path) -> None:
    # the receiver's path: ClockedSink -> VideoSink; its error reaches the next write and
    # the daemon then aborts the wrapper, which must not throw the salvaged file away
    out = small_disk / "live.mp4"
    sink = ClockedSink(VideoSink(out, SIZE, FPS))
    deadline = time.monotonic() + 20
    error: SinkError | None = None
    seed = 0
    while error is None and time.monotonic() < deadline:
        try:
            sink.write(_noise(seed))
        except SinkError as raised:
            error = raised
        seed += 1
        time.sleep(0.01)
    sink.abort()
    assert isinstance(error, SinkFull), error
    _one_line_naming(error, out)
    assert sorted(os.listdir(small_disk)) == ["live.mp4"]
    assert _decoded(out) == error.frames > 0


def test_a_full_disk_keeps_the_whole_png_frames(small_disk: Path) -> None:
    # was: "inkface: error: No space left on device" (no path), every frame thrown away
    out = small_disk / "frames"
    error, taken = _fill(open_sink(f"{out}/", SIZE, FPS))
    assert isinstance(error, SinkFull) and error.frames == taken > 0
    text = _one_line_naming(error, out)
    assert text == (
        f"No space left on device writing PNG sequence {out}: it holds the first {taken} frames"
    )
    assert sorted(os.listdir(small_disk)) == ["frames"]
    names = sorted(os.listdir(out))
    assert names == [f"frame_{i:06d}.png" for i in range(taken)]
    from inkface.receiver.images import read_png

    assert read_png(out / names[-1]).shape[:2] == (SIZE[1], SIZE[0])  # whole, readable


def test_the_file_size_limit_closes_the_video_too(tmp_path: Path) -> None:
    # EFBIG (RLIMIT_FSIZE) in a child process, so the limit binds only there; no root needed
    out = tmp_path / "limited.mp4"
    script = textwrap.dedent(
        f"""
        import resource, sys
        import numpy as np
        from inkface.receiver.sinks import SinkFull, VideoSink
        resource.setrlimit(resource.RLIMIT_FSIZE, (2 * 2**20, resource.RLIM_INFINITY))
        sink = VideoSink({str(out)!r}, {SIZE!r}, {FPS})
        rng = np.random.default_rng(0)
        for i in range(400):
            try:
                sink.write(rng.integers(0, 256, ({SIZE[1]}, {SIZE[0]}, 3), dtype=np.uint8))
            except SinkFull as error:
                print(error.frames, error)
                sys.exit(0)
        sys.exit("the file size limit was never reached")
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=False
    )
    assert result.returncode == 0, result.stderr
    frames, _, text = result.stdout.strip().partition(" ")
    assert text.startswith(f"File too large writing video {out}: it was closed"), text
    assert sorted(os.listdir(tmp_path)) == ["limited.mp4"]
    assert _decoded(out) == int(frames) > 0
    assert out.stat().st_size <= 2 * 2**20


@pytest.mark.parametrize("failure", [RuntimeError("no encoder today"), KeyboardInterrupt()])
def test_a_failure_after_the_partial_file_is_made_removes_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failure: BaseException
) -> None:
    # was: only OSError/FFmpegError/ValueError removed the temp file made by mkstemp
    import av

    def fail(*args: object, **kwargs: object) -> None:
        raise failure

    monkeypatch.setattr(av, "open", fail)
    with pytest.raises(type(failure)):
        VideoSink(tmp_path / "out.mp4", (64, 48), FPS)
    assert os.listdir(tmp_path) == []


def test_the_partial_file_is_recognisable_while_it_is_written(tmp_path: Path) -> None:
    sink = open_sink(tmp_path / "out.mp4", (64, 48), FPS)
    sink.write(np.zeros((48, 64, 3), np.uint8))
    names = sorted(os.listdir(tmp_path))
    prefix = f".out.mp4.{_partial.PARTIAL_TAG}-{os.getpid()}-"
    assert len(names) == 2 and all(n.startswith(prefix) and n.endswith(".tmp") for n in names)
    assert any(n.endswith(".reserve.tmp") for n in names)  # the room kept to finish it
    sink.close()
    assert os.listdir(tmp_path) == ["out.mp4"]
    assert _decoded(tmp_path / "out.mp4") == 1


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_only_stale_partials_of_the_same_output_are_removed(tmp_path: Path) -> None:
    # was: every killed run left a .out.mp4.XXXX.tmp behind, for good
    dead, alive = _dead_pid(), os.getppid()
    tag = _partial.PARTIAL_TAG
    stale = [
        f".out.mp4.{tag}-{dead}-a1b2c3d4.tmp",  # its process is gone
        f".out.mp4.{tag}-{dead}-a1b2c3d4.reserve.tmp",
        f".out.mp4.{tag}-{alive}-oldoldol.tmp",  # a live pid, but untouched for 20 min
    ]
    kept = [
        f".out.mp4.{tag}-{alive}-recentxx.tmp",  # a live pid, recent: maybe in use
        f".out.mp4.{tag}-{dead}-lockedxx.tmp",  # locked: being written (another namespace)
        f".other.mp4.{tag}-{dead}-a1b2c3d4.tmp",  # another output's
        ".out.mp4.k2j3h4g5.tmp",  # not our pattern (an older inkface, someone else)
        f".out.mp4.{tag}-notapid-x.tmp",
        f".out.mp4.{tag}-{dead}-link.tmp",  # a link: never followed, never removed
    ]
    for name in stale + kept[:-1]:
        (tmp_path / name).write_bytes(b"partial")
    (tmp_path / kept[-1]).symlink_to(tmp_path / kept[0])
    (tmp_path / f".out.mp4.{tag}-{dead}-folder.tmp").mkdir()  # a PNG folder's, stale
    stale.append(f".out.mp4.{tag}-{dead}-folder.tmp")
    old = time.time() - 1200
    os.utime(tmp_path / stale[2], (old, old))
    lock = os.open(tmp_path / kept[1], os.O_RDONLY)
    fcntl.flock(lock, fcntl.LOCK_EX)
    try:
        open_sink(tmp_path / "out.mp4", (64, 48), FPS).abort()
    finally:
        os.close(lock)
    assert sorted(os.listdir(tmp_path)) == sorted(kept)


def test_an_error_after_open_names_the_output(tmp_path: Path) -> None:
    # the partial file vanished under the sink (an outside cleaner): the error names out.mp4
    sink = open_sink(tmp_path / "out.mp4", (64, 48), FPS)
    sink.write(np.zeros((48, 64, 3), np.uint8))
    for name in os.listdir(tmp_path):
        (tmp_path / name).unlink()
    with pytest.raises(SinkError) as info:
        sink.close()
    _one_line_naming(info.value, tmp_path / "out.mp4")
    assert os.listdir(tmp_path) == []
