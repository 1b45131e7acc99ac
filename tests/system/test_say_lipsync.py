"""``inkface say`` (video with sound, .ifp, --wav) and ``inkface lipsync`` end to end."""

from __future__ import annotations

import wave
from pathlib import Path

import av
import numpy as np

from inkface.cli import main
from inkface.protocol import read_recording


def test_say_writes_a_recording_with_its_text_and_a_wav(tmp_path: Path) -> None:
    rec, wav = tmp_path / "talk.ifp", tmp_path / "talk.wav"
    assert main(["say", "Bob made my map.", "-o", str(rec), "--wav", str(wav)]) == 0
    recording = read_recording(rec)
    assert recording.metadata["text"] == "Bob made my map."
    lips = recording.parameters()[:, 8] + recording.parameters()[:, 9]
    assert lips.min() < 0.2 and lips.max() > 0.5
    with wave.open(str(wav)) as sound:
        assert sound.getnframes() / sound.getframerate() > 0.5


def test_say_video_has_sound_and_lipsync_follows_it(tmp_path: Path) -> None:
    video = tmp_path / "talk.mp4"
    assert (
        main(["say", "Hello there.", "--artset", "ink", "-o", str(video), "--size", "160x120"]) == 0
    )
    with av.open(str(video)) as container:
        kinds = sorted((s.type, s.codec_context.name) for s in container.streams)
        assert kinds == [("audio", "aac"), ("video", "h264")]
        sound = np.concatenate([f.to_ndarray().reshape(-1) for f in container.decode(audio=0)])
    assert float(np.abs(sound).max()) > 0.05
    rec = tmp_path / "voice.ifp"
    assert main(["lipsync", str(video), "-o", str(rec)]) == 0
    lips = read_recording(rec).parameters()
    assert np.ptp(lips[:, 9]) > 0.1


def test_say_webm_has_opus(tmp_path: Path) -> None:
    video = tmp_path / "talk.webm"
    assert main(["say", "Hi.", "--artset", "ink", "-o", str(video), "--size", "96x64"]) == 0
    with av.open(str(video)) as container:
        assert sorted(s.codec_context.name for s in container.streams) == ["opus", "vp9"]


def test_lipsync_of_a_file_without_sound_is_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    silent = tmp_path / "silent.txt"
    silent.write_text("not audio")
    assert main(["lipsync", str(silent), "-o", str(tmp_path / "r.ifp")]) == 2
    assert "audio" in capsys.readouterr().err
