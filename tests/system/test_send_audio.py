"""``inkface send --audio``: an espeak-ng WAV over real UDP drives the mouth, alone (the
eyes blink by themselves) or beside a camera (which keeps the eyes and brows); a
microphone that isn't there is one line."""

from __future__ import annotations

import re
import socket
import threading
import time
import wave
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from inkface import cli
from inkface.protocol import FrameReceived, ReceiverSession, read_recording
from inkface.sender.speech import synthesise
from inkface.sender.visemes import mouth_track, opening

TEXT = "Bob, my mother made a map of the mountains. Please bring me a bowl of warm soup."


class Receiver:
    """A UDP socket and a ReceiverSession on a thread: the frames decoded, and when."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"
        self.session = ReceiverSession()
        self.frames: list[FrameReceived] = []
        self.arrivals: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._listen, daemon=True)
        self._thread.start()

    def _listen(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            now = time.monotonic()
            for event in self.session.receive_datagram(data, now):
                if isinstance(event, FrameReceived):
                    self.frames.append(event)
                    self.arrivals.append(now)

    def parameters(self, settle_s: float = 0.3) -> np.ndarray:
        time.sleep(settle_s)  # the last datagrams on their way
        self._stop.set()
        self._thread.join()
        self.sock.close()
        return np.array([f.parameters() for f in self.frames])


@pytest.fixture()
def receiver() -> Iterator[Receiver]:
    made = Receiver()
    yield made
    made._stop.set()


@pytest.fixture(scope="module")
def speech_wav(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    """espeak-ng's WAV of TEXT, and the phoneme-derived lip opening at 30 fps."""
    speech = synthesise(TEXT)
    path = tmp_path_factory.mktemp("voice") / "speech.wav"
    with wave.open(str(path), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(speech.sample_rate)
        out.writeframes((np.clip(speech.samples, -1, 1) * 32767).astype("<i2").tobytes())
    frames = int(speech.duration_s * 30)
    return path, opening(mouth_track(speech.phones, 30, frames))


def _best_correlation(a: np.ndarray, b: np.ndarray, lags: int = 8) -> float:
    """The highest correlation of a[k + lag] with b[k], |lag| <= lags frames."""
    best = -1.0
    for lag in range(-lags, lags + 1):
        x, y = (a[lag:], b) if lag >= 0 else (a, b[-lag:])
        n = min(len(x), len(y))
        if n > 10 and np.std(x[:n]) > 0 and np.std(y[:n]) > 0:
            best = max(best, float(np.corrcoef(x[:n], y[:n])[0, 1]))
    return best


def test_audio_alone_drives_the_mouth_in_real_time_and_the_eyes_blink(
    speech_wav: tuple[Path, np.ndarray], receiver: Receiver, tmp_path: Path
) -> None:
    wav, truth = speech_wav
    record = tmp_path / "voice.ifp"
    argv = ["send", "--audio", str(wav), "--to", receiver.address, "--record", str(record)]
    began = time.monotonic()
    assert cli.main(argv) == 0
    took = time.monotonic() - began
    params = receiver.parameters()
    duration = len(truth) / 30
    # the file plays in real time: the stream spans the speech, not a burst
    assert took >= duration - 0.1
    assert receiver.arrivals[-1] - receiver.arrivals[0] >= duration - 0.3
    assert abs(len(params) - len(truth)) <= 2
    lips = params[:, 8] + params[:, 9]
    n = min(len(lips), len(truth))
    assert np.corrcoef(lips[:n], truth[:n])[0, 1] > 0.55  # frame k is the voice's frame k
    assert lips.max() - lips.min() > 0.3 and lips.min() < 0.2  # opens on vowels, closes
    # the eyes blink by themselves (about 17 a minute; the first within the speech)
    lids = params[:, 3]
    assert lids.max() > 0.1 and lids.min() < 0.03
    assert np.array_equal(params[:, 3], params[:, 4])
    # pose and brows neutral
    assert np.ptp(params[:, [0, 1, 2, 5, 6]], axis=0).max() < 1e-9
    assert read_recording(record).metadata["source"].startswith("voice of audio of speech.wav")


def _send_with_camera(video: Path, wav: Path, mouth: str) -> np.ndarray:
    receiver = Receiver()
    argv = ["send", str(video), "--audio", str(wav), "--mouth", mouth, "--to", receiver.address]
    assert cli.main(argv) == 0
    return receiver.parameters()


def test_camera_drives_eyes_and_voice_the_mouth(
    speech_wav: tuple[Path, np.ndarray], short_video: Path
) -> None:
    wav, truth = speech_wav
    voiced = _send_with_camera(short_video, wav, "audio")
    camera = _send_with_camera(short_video, wav, "camera")
    n = min(len(voiced), len(camera))
    assert n >= 60
    # eyes, brows, pose: the camera's in both runs (the tracker sees the same frames)
    for index in (0, 3, 5):
        a, b = voiced[:n, index], camera[:n, index]
        assert np.abs(a - b).mean() < 0.02 + 0.2 * np.ptp(b), index
    # the mouth: the voice's in one (it follows the speech), the camera's in the other
    heard = voiced[:n, 8] + voiced[:n, 9]
    seen = camera[:n, 8] + camera[:n, 9]
    assert _best_correlation(heard, truth[:n]) > 0.5
    assert _best_correlation(heard, truth[:n]) > _best_correlation(seen, truth[:n]) + 0.2
    assert np.abs(heard - seen).mean() > 0.03


def test_mix_and_mode_combinations() -> None:
    from inkface.protocol import NEUTRAL
    from inkface.sender._send_voice import mouth_of
    from inkface.sender.voice import MouthFrame

    camera = np.array(NEUTRAL, dtype=np.float64)
    camera[7:10] = (0.6, 0.2, 0.4)
    loud = MouthFrame(0, 0.0, (0.9, 0.1, 0.1), 0.2, "A", np.zeros(1), level=1.0)
    quiet = MouthFrame(0, 0.0, (0.9, 0.1, 0.1), 0.2, "A", np.zeros(1), level=0.2)
    assert np.allclose(mouth_of(camera, loud, "audio")[7:10], (0.9, 0.1, 0.1))
    assert np.allclose(mouth_of(camera, loud, "camera"), camera)
    assert np.allclose(mouth_of(camera, loud, "mix")[7:10], (0.6, 0.15, 0.25))
    assert np.allclose(mouth_of(camera, quiet, "mix"), camera)
    assert np.allclose(mouth_of(camera, None, "audio"), camera)  # no voice: the camera's


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["send", "--to", "127.0.0.1:9"], "give a SOURCE"),
        (["send", "--audio", "hw-mic-7", "--to", "127.0.0.1:9"], "voice extra|audio device"),
        (["send", "--audio", "missing.wav", "--to", "127.0.0.1:9"], "no such file"),
        (["send", "sample", "--mouth", "mix", "--to", "127.0.0.1:9"], "--mouth mix needs --audio"),
    ],
)
def test_bad_audio_requests_are_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(message, err), err


def test_mouth_camera_without_a_camera_is_refused(
    speech_wav: tuple[Path, np.ndarray], capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["send", "--audio", str(speech_wav[0]), "--mouth", "mix", "--to", "127.0.0.1:9"]
    assert cli.main(argv) == 2
    assert "needs a camera or video SOURCE" in capsys.readouterr().err


def test_a_device_that_is_not_there_is_one_line_through_sounddevice(
    capsys: pytest.CaptureFixture[str],
) -> None:
    try:  # the voice extra, with PortAudio (OSError: the library itself is missing)
        import sounddevice  # type: ignore[import-not-found, unused-ignore]
    except (ImportError, OSError) as error:
        pytest.skip(f"sounddevice cannot load here: {error}")
    inputs = [d for d in sounddevice.query_devices() if d["max_input_channels"] > 0]
    if inputs:
        pytest.skip("this machine has an input device")
    assert cli.main(["send", "--audio", "default", "--to", "127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot open audio device 'default'" in err
