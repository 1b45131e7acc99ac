"""``--sink virtualcam[:DEVICE]`` (issue 17).

These machines have no ``/dev/video*`` and can't load v4l2loopback, so: the error path
runs for real (pyvirtualcam installed, no device: one line naming the fix, exit 2), and
the frame conversion and pacing run with a camera of our own handed to the sink, up to
the call that would go into pyvirtualcam (``camera.send``). What a real device does
with the frames is not tested here (docs/output.md says so).

The ``--sink - | ffmpeg -f rawvideo ...`` route is run into a file, as documented.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from inkface import cli
from inkface.protocol import NEUTRAL, Recording, write_recording
from inkface.receiver.sinks import SinkError, open_sink
from inkface.receiver.virtualcam import Pacer, VirtualCameraSink, camera_fix

INKFACE = [sys.executable, "-m", "inkface.cli"]


class FakeCamera:
    """What pyvirtualcam.Camera would get: each frame with the time it was sent."""

    def __init__(self, clock: object = time.monotonic) -> None:
        self.sent: list[tuple[float, np.ndarray]] = []
        self.closed = False
        self.device = "/dev/video-fake"
        self._clock = clock
        self._lock = threading.Lock()

    def send(self, frame: np.ndarray) -> None:
        with self._lock:
            self.sent.append((self._clock(), frame.copy()))  # type: ignore[operator]

    def close(self) -> None:
        self.closed = True


class FakeTime:
    """A clock that only moves when the code under test sleeps (or the test says so)."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cam-rec") / "face.ifp"
    write_recording(path, Recording.from_parameters(30.0, np.tile(NEUTRAL, (9, 1))))
    return path


# -- the error path, for real -----------------------------------------------------------
def _no_device() -> None:
    pytest.importorskip("pyvirtualcam")
    if list(Path("/dev").glob("video*")):
        pytest.skip("this machine has a /dev/video* device: the no-device path can't be run")


def test_render_to_virtualcam_without_a_device_says_how_to_get_one(
    recording: Path, artset_path: Path
) -> None:
    _no_device()
    command = [*INKFACE, "render", str(recording), "--artset", str(artset_path)]
    done = subprocess.run(
        [*command, "-o", "virtualcam"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "no virtual camera" in lines[0]
    assert "sudo modprobe v4l2loopback devices=1" in lines[0]


def test_receive_to_a_named_device_that_is_not_there(artset_path: Path) -> None:
    _no_device()
    command = [*INKFACE, "receive", "--listen", "127.0.0.1:0", "--artset", str(artset_path)]
    done = subprocess.run(
        [*command, "--sink", "virtualcam:/dev/video7", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert "/dev/video7" in lines[-1] and "modprobe v4l2loopback" in lines[-1], done.stderr
    assert "Traceback" not in done.stderr


def test_the_fix_names_obs_elsewhere() -> None:
    assert "modprobe v4l2loopback" in camera_fix("linux")
    for platform in ("win32", "darwin"):
        assert "OBS" in camera_fix(platform) and "Virtual Camera" in camera_fix(platform)


def test_pyvirtualcam_is_imported_only_when_asked_for() -> None:
    code = (
        "import sys\n"
        "from inkface.receiver import sinks, clocked_sink, virtualcam, daemon\n"
        "from inkface.commands import render, receive\n"
        "sinks.open_sink('null', (16, 16), 30).close()\n"
        "assert 'pyvirtualcam' not in sys.modules, 'imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_without_pyvirtualcam_the_error_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyvirtualcam", None)  # import fails
    with pytest.raises(SinkError, match=r"pip install 'inkface\[virtualcam\]'"):
        open_sink("virtualcam", (64, 48), 30)


# -- conversion and pacing, with our own camera ----------------------------------------
def test_rgba_frames_reach_the_camera_as_rgb() -> None:
    camera = FakeCamera()
    fake = FakeTime()
    sink = VirtualCameraSink((8, 6), 30, camera=camera, clock=fake.clock, sleep=fake.sleep)
    rgba = np.random.default_rng(1).integers(0, 256, (6, 8, 4), dtype=np.uint8)
    sink.write(rgba)
    sink.write(rgba[..., :3].copy())
    sink.hold()  # a repeat sends the last frame again
    sink.close()
    assert len(camera.sent) == 3 and camera.closed
    for _, frame in camera.sent:
        assert frame.shape == (6, 8, 3) and frame.dtype == np.uint8
        assert frame.flags.c_contiguous
        assert (frame == rgba[..., :3]).all()
    assert sink.description == "virtual camera /dev/video-fake"
    with pytest.raises(ValueError, match="frame is 4x4"):
        VirtualCameraSink((8, 6), 30, camera=FakeCamera()).write(np.zeros((4, 4, 3), np.uint8))


def test_a_fast_writer_is_paced_to_the_rate() -> None:
    fake = FakeTime()
    camera = FakeCamera(fake.clock)
    sink = VirtualCameraSink((8, 6), 25, camera=camera, clock=fake.clock, sleep=fake.sleep)
    frame = np.zeros((6, 8, 3), np.uint8)
    for _ in range(10):  # as fast as it can: no time passes between writes
        sink.write(frame)
    times = np.array([t for t, _ in camera.sent])
    assert np.allclose(np.diff(times), 1 / 25)
    assert sink.pacer.waited_s == pytest.approx(9 / 25)


def test_a_late_writer_is_not_made_to_catch_up_in_a_burst() -> None:
    fake = FakeTime()
    pacer = Pacer(30, fake.clock, fake.sleep)
    pacer.wait()
    fake.now += 0.5  # a long stall (15 slots)
    pacer.wait()  # at once: the slots start again from now
    pacer.wait()  # then one slot later, not at once
    assert fake.slept == [pytest.approx(1 / 30)]
    fake.now += 1 / 30 + 0.01  # a little late: sent at once, the next slot kept
    pacer.wait()
    assert len(fake.slept) == 1


def test_render_paces_a_recording_to_real_time(recording: Path, artset_path: Path) -> None:
    """``inkface render`` into the camera sink (realtime) sends each frame in its slot."""
    from inkface.commands.render import render_recording
    from inkface.protocol import read_recording
    from inkface.receiver.artset import load_artset

    camera = FakeCamera()
    sink = VirtualCameraSink((64, 48), 30, camera=camera)
    start = time.monotonic()
    written = render_recording(read_recording(recording), load_artset(artset_path), sink)
    sink.close()
    took = time.monotonic() - start
    assert written == 9 and len(camera.sent) == 9
    times = np.array([t for t, _ in camera.sent])
    assert 8 / 30 - 0.02 <= times[-1] - times[0] <= 8 / 30 + 0.15, times - times[0]
    assert took >= 8 / 30 - 0.02


def test_a_live_receiver_gives_the_camera_a_steady_rate() -> None:
    """Behind a ClockedSink (what ``inkface receive`` puts a camera behind): no lag, one
    frame per slot, repeats when the renderer is slower than the camera's rate."""
    from inkface.receiver.clocked_sink import ClockedSink, is_clockable

    camera = FakeCamera()
    sink = VirtualCameraSink((8, 6), 30, camera=camera)
    assert is_clockable(sink)
    live = ClockedSink(sink)
    assert live.lag_s == 0.0
    start = time.monotonic()
    for k in range(6):  # 10 frames a second for 0.6 s
        live.write(np.full((6, 8, 3), k, np.uint8))
        time.sleep(0.1)
    live.close()
    times = np.array([t for t, _ in camera.sent]) - start
    assert 15 <= len(times) <= 21, len(times)  # ~0.6 s at 30 fps
    gaps = np.diff(times)
    assert np.median(gaps) == pytest.approx(1 / 30, abs=0.006), gaps
    values = [int(frame[0, 0, 0]) for _, frame in camera.sent]
    assert values == sorted(values) and set(values) >= {0, 5}  # each shown, in order
    assert live.repeated >= 8 and camera.closed
    assert times[0] < 0.05  # the first frame at once: no lag for a camera


# -- the ffmpeg route, into a file ------------------------------------------------------
def test_raw_frames_through_ffmpeg_as_documented(
    recording: Path, artset_path: Path, tmp_path: Path
) -> None:
    """docs/output.md's route, ``... -f v4l2 /dev/videoN`` replaced by a file."""
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        pytest.skip("ffmpeg is not installed")
    out = tmp_path / "route.mkv"
    inkface = " ".join(INKFACE)
    pipeline = (
        f"{inkface} render {recording} --artset {artset_path} -o - --size 640x480 --fps 30"
        f" | {ffmpeg} -v error -f rawvideo -pix_fmt rgb24 -s 640x480 -r 30 -i - "
        f"-pix_fmt yuv420p -f matroska {out}"
    )
    subprocess.run(["bash", "-o", "pipefail", "-c", pipeline], check=True, timeout=120)
    import av

    with av.open(str(out)) as container:
        frames = list(container.decode(video=0))
    assert len(frames) == 9 and (frames[0].width, frames[0].height) == (640, 480)


def test_cli_error_is_one_line(recording: Path, artset_path: Path) -> None:
    _no_device()
    code = cli.main(["render", str(recording), "--artset", str(artset_path), "-o", "virtualcam"])
    assert code == 2
