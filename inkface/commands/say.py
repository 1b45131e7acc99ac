"""``inkface say TEXT|--file FILE --artset NAME -o OUT``: a talking cartoon from text.

espeak-ng speaks the text (``sender.speech``: audio and phone timing from the same
synthesis); the phones become visemes and mouth parameters with coarticulation
(``sender.visemes``), the eyes blink naturally (``sender.blinks``), pose and brows stay
neutral. ``-o OUT.mp4`` / ``OUT.webm`` renders that face as ``inkface render`` does
(``inkface.commands.render.render_recording``) into a video with the speech as its audio
track (AAC in mp4, Opus in webm: ``receiver.sinks.VideoSink(audio=...)``, muxed as the
frames go, so nothing is decoded twice); ``-o REC.ifp`` writes the recording (its
metadata holds the text, the voice and the rate); ``--wav OUT.wav`` also writes the
speech, 16-bit mono.

This file composes; it knows nothing of how speech, visemes or drawings work.
"""

from __future__ import annotations

import argparse
import math
import sys
import wave
import zlib
from pathlib import Path

import numpy as np

from inkface._options import add_artset
from inkface.protocol import InkfaceError, Recording, check_not_input, check_output, write_recording
from inkface.sender.blinks import eyelid_track
from inkface.sender.speech import DEFAULT_RATE_WPM, DEFAULT_VOICE, Speech, synthesise
from inkface.sender.visemes import mouth_track
from inkface.sender.voice import face_parameters

__all__ = ["configure", "recording_of", "run", "write_wav"]

FPS = 30.0
TEXT_FILE_LIMIT = 64 * 1024


class SayError(InkfaceError):
    """A ``say`` that cannot start: no text, a bad output."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("text", nargs="?", metavar="TEXT", help="what to say")
    parser.add_argument("--file", type=Path, metavar="FILE", help="read the text from FILE")
    add_artset(parser, help="art set for a video output: an installed name or a folder")
    parser.add_argument(
        "-o", "--output", required=True, metavar="OUT",
        help="OUT.mp4 (H.264 + AAC), OUT.webm (VP9 + Opus) or REC.ifp (the recording)",
    )  # fmt: skip
    parser.add_argument("--voice", default=DEFAULT_VOICE, metavar="V", help="espeak-ng voice")
    parser.add_argument(
        "--rate", type=int, default=DEFAULT_RATE_WPM, metavar="WPM",
        help=f"words per minute (default {DEFAULT_RATE_WPM})",
    )  # fmt: skip
    parser.add_argument("--wav", type=Path, metavar="OUT.wav", help="also write the speech")
    parser.add_argument(
        "--size", default="640x480", metavar="WxH", help="video size (default 640x480)"
    )


def _text(args: argparse.Namespace) -> str:
    if (args.text is None) == (args.file is None):
        raise SayError("give the text or --file FILE (one of them)")
    if args.file is None:
        return str(args.text)
    from inkface.protocol import read_input

    data = read_input(args.file, "text file", limit=TEXT_FILE_LIMIT)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise SayError(f"text file {args.file} is not UTF-8") from None


def recording_of(speech: Speech, fps: float = FPS) -> Recording:
    """The face that says ``speech``: visemes on the mouth, blinks on the eyes."""
    frames = max(1, math.ceil(speech.duration_s * fps))
    mouth = mouth_track(speech.phones, fps, frames)
    eyelids = eyelid_track(frames, fps, seed=zlib.crc32(speech.text.encode("utf-8")))
    metadata: dict[str, object] = {
        "tool": "inkface say",
        "text": speech.text,
        "voice": speech.voice,
        "rate_wpm": speech.rate_wpm,
    }
    return Recording.from_parameters(fps, face_parameters(mouth, eyelids), metadata=metadata)


def write_wav(path: Path, speech: Speech) -> None:
    """16-bit mono PCM WAV of the speech."""
    pcm = np.clip(np.round(speech.samples * 32767.0), -32768, 32767).astype("<i2")
    with wave.open(str(path), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(speech.sample_rate)
        out.writeframes(pcm.tobytes())


def _kind(output: str) -> str:
    suffix = Path(output).suffix.lower()
    if suffix in (".mp4", ".webm"):
        return "video"
    if suffix == ".ifp":
        return "recording"
    raise SayError(f"-o {output}: use OUT.mp4, OUT.webm or REC.ifp")


def run(args: argparse.Namespace) -> int:
    kind = _kind(args.output)
    if kind == "video" and args.artset is None:
        raise SayError(f"-o {args.output}: a video needs --artset NAME")
    text = _text(args)
    check_output(args.output, "say output")
    check_not_input(args.output, (args.file, args.wav, args.artset), "say output")
    if args.wav is not None:
        check_output(args.wav, "wav output")
    speech = synthesise(text, args.voice, args.rate)
    recording = recording_of(speech)
    if kind == "recording":
        write_recording(args.output, recording)
    else:
        _render(args, recording, speech)
    if args.wav is not None:
        write_wav(args.wav, speech)
    print(
        f"inkface say: {speech.duration_s:.2f} s of speech, {len(speech.phones)} phones, "
        f"{len(recording)} frames to {args.output}",
        file=sys.stderr,
    )
    return 0


def _render(args: argparse.Namespace, recording: Recording, speech: Speech) -> None:
    from inkface.commands.render import render_recording
    from inkface.receiver import gl
    from inkface.receiver.artset import load_artset
    from inkface.receiver.sinks import Soundtrack, VideoSink, parse_size

    size = parse_size(args.size)
    artset = load_artset(args.artset)
    soundtrack = Soundtrack(speech.samples, speech.sample_rate)
    ctx = gl.create_context()
    try:
        with VideoSink(args.output, size, recording.fps, audio=soundtrack) as sink:
            render_recording(recording, artset, sink, fps=recording.fps, ctx=ctx)
    finally:
        ctx.release()
