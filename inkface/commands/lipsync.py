"""``inkface lipsync AUDIO -o REC.ifp``: a recording whose mouth follows a voice.

AUDIO is any file PyAV decodes (WAV, MP3, the audio track of a video). Its sound goes
through the causal analyser a live ``send --audio`` uses (``sender.voice``, 16 kHz,
30 fps), the eyes blink naturally (``sender.blinks``), pose and brows stay neutral. The
recording's metadata names the source and the tool.

This file composes; it knows nothing of how the voice is heard.
"""

from __future__ import annotations

import argparse
import sys
import zlib
from pathlib import Path

import numpy as np

from inkface.protocol import Recording, check_not_input, check_output, write_recording
from inkface.sender.audio_source import read_audio
from inkface.sender.blinks import eyelid_track
from inkface.sender.voice import VoiceConfig, analyse, face_parameters

__all__ = ["configure", "run"]

FPS = 30.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("audio", metavar="AUDIO", help="a sound file, or a video with sound")
    parser.add_argument("-o", "--output", required=True, metavar="REC.ifp", help="the recording")


def run(args: argparse.Namespace) -> int:
    check_output(args.output, "recording")
    check_not_input(args.output, (args.audio,), "recording")
    clip = read_audio(args.audio)
    frames = analyse(clip.samples, clip.sample_rate, VoiceConfig(fps=FPS))
    mouth = np.array([frame.mouth for frame in frames]).reshape(-1, 3)
    eyelids = eyelid_track(len(frames), FPS, seed=zlib.crc32(Path(args.audio).name.encode()))
    metadata: dict[str, object] = {"tool": "inkface lipsync", "source": clip.description}
    recording = Recording.from_parameters(FPS, face_parameters(mouth, eyelids), metadata=metadata)
    write_recording(args.output, recording)
    print(
        f"inkface lipsync: {clip.duration_s:.2f} s of audio, {len(recording)} frames "
        f"to {args.output}",
        file=sys.stderr,
    )
    return 0
