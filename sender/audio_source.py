"""Where voice comes from: the audio track of any file PyAV decodes, or a microphone.

This file knows decoding (PyAV) and capture (``sounddevice``, the ``voice`` extra,
imported only when a device is asked for); it knows nothing about mouths
(``sender.voice``) or the network. Everything comes out as mono float32 in -1..1 at one
rate (``RATE_HZ`` unless asked otherwise), in blocks.

``open_audio(spec)``: an existing file is decoded; anything else names an input device
(``default``, an index ``0``, ``1``..., or part of a device's name as
``python -m sounddevice`` lists them). A device that cannot be opened, or no
``sounddevice`` installed, is an ``AudioError`` of one line.
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError

__all__ = [
    "RATE_HZ",
    "AudioClip",
    "AudioError",
    "AudioSource",
    "FileAudio",
    "MicrophoneAudio",
    "open_audio",
    "read_audio",
    "resample",
]

RATE_HZ = 16_000
"""The rate audio is analysed at: speech's formants and fricatives all lie below 8 kHz."""
BLOCK_S = 0.02
"""Capture block, seconds (a microphone delivers this much at a time)."""
FILE_LIMIT_S = 3600.0
"""Longest audio a file may hold, seconds (an hour: 230 MB of float32 at 16 kHz)."""

Samples = npt.NDArray[np.float32]


class AudioError(InkfaceError):
    """Audio that cannot be read: no such file, no audio track, no such device."""


@dataclass(frozen=True, slots=True, eq=False)
class AudioClip:
    """Decoded audio."""

    samples: Samples
    """(N,) mono float32 in -1..1."""
    sample_rate: int
    description: str

    @property
    def duration_s(self) -> float:
        return len(self.samples) / self.sample_rate


def read_audio(path: str | os.PathLike[str], sample_rate: int = RATE_HZ) -> AudioClip:
    """The first audio track of ``path`` (a WAV, MP3, the sound of an MP4...), mono at
    ``sample_rate``; AudioError for a missing file, a file with no audio, or junk."""
    import av  # local: PyAV is heavy to import

    target = Path(path)
    if not target.is_file():
        raise AudioError(f"audio {target}: no such file")
    try:
        with av.open(str(target)) as container:
            if not container.streams.audio:
                raise AudioError(f"audio {target}: the file has no audio track")
            samples = _decode(container, sample_rate, target)
    except av.FFmpegError as error:
        raise AudioError(f"audio {target}: cannot decode it: {error}") from None
    if not len(samples):
        raise AudioError(f"audio {target}: the audio track is empty")
    return AudioClip(samples, sample_rate, f"audio of {target.name}")


def _decode(container: Any, sample_rate: int, target: Path) -> Samples:
    import av

    stream = container.streams.audio[0]
    resampler = av.AudioResampler(format="flt", layout="mono", rate=sample_rate)
    pieces: list[Samples] = []
    total = 0
    for frame in container.decode(stream):
        for out in resampler.resample(frame):
            piece = out.to_ndarray().reshape(-1).astype(np.float32)
            pieces.append(piece)
            total += len(piece)
        if total > FILE_LIMIT_S * sample_rate:
            raise AudioError(f"audio {target}: longer than {FILE_LIMIT_S:g} s")
    for out in resampler.resample(None):
        pieces.append(out.to_ndarray().reshape(-1).astype(np.float32))
    samples = np.concatenate(pieces) if pieces else np.zeros(0, np.float32)
    return np.clip(samples, -1.0, 1.0).astype(np.float32)


def resample(samples: npt.ArrayLike, rate: int, to_rate: int = RATE_HZ) -> Samples:
    """Mono float32 ``samples`` at ``rate`` -> at ``to_rate`` (FFmpeg's resampler)."""
    import av

    source = np.ascontiguousarray(np.asarray(samples, dtype=np.float32).reshape(1, -1))
    if rate == to_rate:
        return source.reshape(-1).copy()
    frame = av.AudioFrame.from_ndarray(source, format="flt", layout="mono")
    frame.sample_rate = rate
    resampler = av.AudioResampler(format="flt", layout="mono", rate=to_rate)
    pieces = [out.to_ndarray().reshape(-1) for out in resampler.resample(frame)]
    pieces += [out.to_ndarray().reshape(-1) for out in resampler.resample(None)]
    return np.concatenate(pieces).astype(np.float32) if pieces else np.zeros(0, np.float32)


class AudioSource:
    """Blocks of mono float32 at ``sample_rate``; iterate once, then ``close()``."""

    sample_rate: int = RATE_HZ
    description: str = "audio"
    live: bool = False

    def __iter__(self) -> Iterator[Samples]:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self) -> AudioSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FileAudio(AudioSource):
    """A decoded file, handed out in ``BLOCK_S`` blocks (the caller paces it)."""

    def __init__(self, path: str | os.PathLike[str], sample_rate: int = RATE_HZ) -> None:
        self.clip = read_audio(path, sample_rate)
        self.sample_rate = sample_rate
        self.description = self.clip.description

    def __iter__(self) -> Iterator[Samples]:
        block = max(1, int(round(BLOCK_S * self.sample_rate)))
        for start in range(0, len(self.clip.samples), block):
            yield self.clip.samples[start : start + block]


class MicrophoneAudio(AudioSource):
    """An input device through ``sounddevice`` (PortAudio), read by its callback into a
    bounded queue (the oldest block goes when the reader falls behind)."""

    live = True

    def __init__(self, device: str, sample_rate: int = RATE_HZ, queue_blocks: int = 50) -> None:
        sounddevice = _import_sounddevice()
        self.sample_rate = sample_rate
        self.description = f"microphone {device}"
        self._blocks: queue.Queue[Samples | None] = queue.Queue(maxsize=queue_blocks)
        self._closed = threading.Event()
        self.overflows = 0
        try:
            self._stream: Any = sounddevice.InputStream(
                samplerate=sample_rate,
                channels=1,
                dtype="float32",
                blocksize=max(1, int(round(BLOCK_S * sample_rate))),
                device=_device_argument(device),
                callback=self._on_block,
            )
            self._stream.start()
        except Exception as error:  # noqa: BLE001 - PortAudioError, ValueError: no such device
            raise AudioError(
                f"cannot open audio device {device!r}: {_one_line(error)} "
                "('python -m sounddevice' lists the devices)"
            ) from None

    def _on_block(self, data: Any, frames: int, time_info: Any, status: Any) -> None:
        if status:
            self.overflows += 1
        block = np.asarray(data, dtype=np.float32).reshape(-1).copy()
        try:
            self._blocks.put_nowait(block)
        except queue.Full:
            self._blocks.get_nowait()
            self._blocks.put_nowait(block)

    def __iter__(self) -> Iterator[Samples]:
        while not self._closed.is_set():
            try:
                block = self._blocks.get(timeout=0.2)
            except queue.Empty:
                continue
            if block is None:
                return
            yield block

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        try:
            self._stream.stop()
            self._stream.close()
        except Exception:  # noqa: BLE001, S110 - closing a device that already went
            pass
        with contextlib.suppress(queue.Full):
            self._blocks.put_nowait(None)


def _import_sounddevice() -> Any:
    try:
        import sounddevice  # type: ignore[import-not-found, unused-ignore]
    except (ImportError, OSError) as error:  # OSError: the PortAudio library is missing
        raise AudioError(
            "an audio device needs the voice extra (sounddevice and PortAudio): "
            f"pip install 'inkface[voice]' ({_one_line(error)})"
        ) from None
    return sounddevice


def _device_argument(device: str) -> int | str | None:
    text = device.strip()
    if text in ("", "default"):
        return None
    return int(text) if text.isdigit() else text


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def open_audio(spec: str, sample_rate: int = RATE_HZ) -> AudioSource:
    """A file's audio when ``spec`` is an existing file, else the input device it names."""
    if Path(spec).is_file():
        return FileAudio(spec, sample_rate)
    if os.sep in spec or Path(spec).suffix[1:].isalpha():
        raise AudioError(f"audio {spec}: no such file")
    return MicrophoneAudio(spec, sample_rate)
