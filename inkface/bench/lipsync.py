"""``inkface bench lipsync``: the audio-only mouth (``sender.voice``) against known mouths.

Synthetic speech (``synthetic``): espeak-ng speaks ``SENTENCES`` (en-us, 175 words a
minute; none of them is among the analyser's training sentences); the true mouth is the
phoneme-derived one (``sender.visemes.mouth_track`` of espeak-ng's own phone timing), the
estimate the analyser's on the same audio at 16 kHz, 30 fps. Figures, over all the
sentences' frames together: ``correlation`` (Pearson, of the lip opening: upper + lower
lip), ``offset_ms`` (the lag of the best cross-correlation, positive: the estimate comes
late; refined between frames by a parabola), ``cpu_ms_per_frame`` (median and p99 of
``VoiceAnalyser.push`` for one frame's samples, this process's CPU time), ``frames``.

Real speech (``real``): the audio tracks of DATA/video/liveportrait_d3.mp4, d18 and d19
(and d9, d11, d12, d20, the other clips whose tracks carry sound), against the mouth
opening the face tracker measures on the same video (``inkface.tracking.track_video``),
over the frames it tracked; the same figures, plus ``audio_peak`` (largest sample). A
track that is digital silence (peak 0: d3, d18 and d19 as shared; ffmpeg's volumedetect
agrees, -91 dB, its floor) has no correlation to give: ``correlation`` and ``offset_ms``
are null and ``note`` says so.

``training`` says what the weights were fitted on and that the bench's sentences are not
among it (``train_test_overlap``: 0).

``--fit`` instead refits ``sender.voice.OPENING_WEIGHTS`` on ``TRAINING_SENTENCES`` and
prints them. This file knows how to score and fit; it knows nothing of how the analyser
hears.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface._options import add_data_dir
from inkface.protocol import InkfaceError
from inkface.sender.audio_source import RATE_HZ, read_audio, resample
from inkface.sender.speech import synthesise
from inkface.sender.visemes import mouth_track, opening
from inkface.sender.voice import MouthFrame, VoiceAnalyser, VoiceConfig
from inkface.shared_data import find_shared_data

__all__ = ["SENTENCES", "TRAINING_SENTENCES", "configure", "run"]

FloatArray = npt.NDArray[np.float64]

SENTENCES = (
    "The quick brown fox jumps over the lazy dog.",
    "Peter Piper picked a peck of pickled peppers.",
    "She sells sea shells by the sea shore.",
    "How about a cup of warm tea with Bob and Mary?",
    "We were away in Ohio, eating yoghurt and judging cheese.",
    "My mother made a map of the mountains.",
    "Father wants to go home.",
    "Please bring me a bowl of soup.",
)
TRAINING_SENTENCES = (
    "The rainbow is a division of white light into many beautiful colours.",
    "These take the shape of a long round arch, with its path high above.",
    "When the sunlight strikes raindrops in the air, they act as a prism.",
    "Many people have tried to explain the phenomenon in physical terms.",
    "A big bad bear bit a boy by the bay.",
    "Mom made mango muffins on Monday morning.",
    "I would like a glass of water, please.",
    "What time does the museum open on Sunday?",
    "Bob bought a bunch of bright blue balloons.",
    "Five very fine violins were delivered on Friday.",
    "Thank you for coming, it was lovely to see you all.",
    "Open the window and let the warm air in.",
    "The old man sat on the porch and watched the boats.",
    "Good morning, how are you doing today?",
    "Papa plays the piano at the pub.",
    "We will meet at the library after lunch.",
    "The birch canoe slid on the smooth planks.",
    "Glue the sheet to the dark blue background.",
    "It is easy to tell the depth of a well.",
    "These days a chicken leg is a rare dish.",
    "Rice is often served in round bowls.",
    "The juice of lemons makes fine punch.",
    "The box was thrown beside the parked truck.",
    "The hogs were fed chopped corn and garbage.",
    "Four hours of steady work faced us.",
    "A large size in stockings is hard to sell.",
    "The boy was there when the sun rose.",
    "A rod is used to catch pink salmon.",
    "The source of the huge river is the clear spring.",
    "Kick the ball straight and follow through.",
    "Help the woman get back to her feet.",
    "A pot of tea helps to pass the evening.",
    "Smoky fires lack flame and heat.",
    "The soft cushion broke the man's fall.",
    "The salt breeze came across from the sea.",
    "The girl at the booth sold fifty bonds.",
    "The small pup gnawed a hole in the sock.",
    "The fish twisted and turned on the bent hook.",
    "Press the pants and sew a button on the vest.",
    "The swan dive was far short of perfect.",
    "The beauty of the view stunned the young boy.",
    "Two blue fish swam in the tank.",
    "Her purse was full of useless trash.",
    "The colt reared and threw the tall rider.",
    "It snowed, rained, and hailed the same morning.",
    "Read verse out loud for pleasure.",
    "Hoist the load to your left shoulder.",
    "Take the winding path to reach the lake.",
    "Note closely the size of the gas tank.",
    "Wipe the grease off his dirty face.",
    "Mend the coat before you go out.",
    "The wrist was badly strained and hung limp.",
    "The stray cat gave birth to kittens.",
    "The young girl gave no clear response.",
    "The meal was cooked before the bell rang.",
    "What joy there is in living.",
    "A king ruled the state in the early days.",
    "The ship was torn apart on the sharp reef.",
    "Sickness kept him home the third week.",
    "The wide road shimmered in the hot sun.",
    "Maybe we can borrow a baby buggy from Pam.",
    "Oh, you know, I am not really sure about that.",
    "Amazing! Put the map back in the bag, Barbara.",
    "Whoever owns the blue boat should move it soon.",
)
"""What ``--fit`` fits the analyser on: none of ``SENTENCES``' texts, each spoken twice
(``TRAINING_VOICES`` x ``TRAINING_RATES``, ``training_takes``)."""
TRAINING_VOICES = ("en-us", "en-gb", "en-us+f3", "en-gb-x-rp", "en-029", "en-us+m3")
TRAINING_RATES = (140, 160, 175, 190, 210)
FIT_RIDGE = 1.0
REAL_CLIPS = ("liveportrait_d3", "liveportrait_d18", "liveportrait_d19")
EXTRA_CLIPS = ("liveportrait_d9", "liveportrait_d11", "liveportrait_d12", "liveportrait_d20")
"""Clips beyond the issue's three whose audio tracks are not silent."""
TARGETS = {"synthetic": "correlation >= 0.7 with |offset_ms| <= 40", "real": "correlation >= 0.5"}
_MAX_LAG_S = 0.2


class BenchError(InkfaceError):
    """The bench cannot run as asked."""


def configure(parser: argparse.ArgumentParser) -> None:
    add_data_dir(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--fit", action="store_true", help="refit the analyser's opening weights and print them"
    )


def _analyse_timed(
    samples: npt.NDArray[np.float32], fps: float
) -> tuple[list[MouthFrame], list[float]]:
    """Frame by frame, as a live stream would push them; each push's CPU time, ms."""
    analyser = VoiceAnalyser(RATE_HZ, VoiceConfig(fps=fps))
    frames: list[MouthFrame] = []
    cpu: list[float] = []
    start = 0
    while start < len(samples):
        end = analyser.frame_end(len(frames))
        began = time.process_time_ns()
        got = analyser.push(samples[start:end])
        cpu.append((time.process_time_ns() - began) / 1e6)
        frames += got
        start = end
    return frames, cpu


def _speech(
    text: str, voice: str = "en-us", rate: int = 175
) -> tuple[Any, npt.NDArray[np.float32]]:
    spoken = synthesise(text, voice, rate)
    return spoken, resample(spoken.samples, spoken.sample_rate, RATE_HZ)


def best_lag(estimate: FloatArray, truth: FloatArray, fps: float) -> float:
    """The lag (ms) of the best cross-correlation, + when ``estimate`` comes late."""
    limit = max(1, int(round(_MAX_LAG_S * fps)))
    scores = np.array(
        [_lagged_correlation(estimate, truth, lag) for lag in range(-limit, limit + 1)]
    )
    best = int(np.nanargmax(scores))
    shift = 0.0
    if 0 < best < len(scores) - 1:
        left, middle, right = scores[best - 1 : best + 2]
        curvature = left - 2 * middle + right
        shift = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    return float((best - limit + shift) * 1000.0 / fps)


def _lagged_correlation(estimate: FloatArray, truth: FloatArray, lag: int) -> float:
    """Correlation of estimate[k + lag] with truth[k]."""
    if lag >= 0:
        a, b = estimate[lag:], truth[: len(truth) - lag]
    else:
        a, b = estimate[:lag], truth[-lag:]
    n = min(len(a), len(b))
    return _correlation(a[:n], b[:n])


def _correlation(a: FloatArray, b: FloatArray) -> float:
    if len(a) < 3 or float(np.std(a)) == 0.0 or float(np.std(b)) == 0.0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def _figures(
    estimate: FloatArray, truth: FloatArray, cpu: list[float], fps: float
) -> dict[str, Any]:
    correlation = _correlation(estimate, truth)
    ok = np.isfinite(correlation)
    return {
        "frames": len(truth),
        "correlation": round(correlation, 3) if ok else None,
        "offset_ms": round(best_lag(estimate, truth, fps), 1) if ok else None,
        "cpu_ms_per_frame": {
            "median": round(statistics.median(cpu), 4),
            "p99": round(float(np.percentile(cpu, 99)), 4),
        },
    }


def synthetic_figures(fps: float = 30.0) -> dict[str, Any]:
    estimates, truths, cpu = [], [], []
    for text in SENTENCES:
        spoken, samples = _speech(text)
        frames, times = _analyse_timed(samples, fps)
        estimates.append(np.array([f.opening for f in frames]))
        truths.append(opening(mouth_track(spoken.phones, fps, len(frames))))
        cpu += times
    figures = _figures(np.concatenate(estimates), np.concatenate(truths), cpu, fps)
    per_sentence = [round(_correlation(e, t), 3) for e, t in zip(estimates, truths, strict=True)]
    return {**figures, "sentences": len(SENTENCES), "per_sentence_correlation": per_sentence}


def real_figures(video: Path) -> dict[str, Any]:
    from inkface.tracking import track_video

    tracked = track_video(video)
    clip = read_audio(video, RATE_HZ)
    peak = float(np.max(np.abs(clip.samples)))
    params = tracked.parameters()
    truth = params[:, 8] + params[:, 9]
    frames, cpu = _analyse_timed(clip.samples, tracked.fps)
    n = min(len(frames), len(truth))
    estimate = np.array([f.opening for f in frames[:n]])
    ok = np.asarray(tracked.tracked[:n], dtype=bool)
    figures = _figures(estimate[ok], truth[:n][ok], cpu, tracked.fps)
    figures["audio_peak"] = round(peak, 4)
    figures["fps"] = tracked.fps
    if peak == 0.0:
        figures.update(correlation=None, offset_ms=None)
        figures["note"] = (
            "the audio track is digital silence (every decoded sample is 0): no speech to follow"
        )
    return figures


def training_takes() -> list[tuple[str, str, int]]:
    """(text, voice, rate) of every training recording: each sentence in two voices at
    two rates (128 recordings, about 6 minutes of speech)."""
    takes = []
    for index, text in enumerate(TRAINING_SENTENCES):
        for take in range(2):
            voice = TRAINING_VOICES[(index + 3 * take) % len(TRAINING_VOICES)]
            rate = TRAINING_RATES[(2 * index + take) % len(TRAINING_RATES)]
            takes.append((text, voice, rate))
    return takes


def training_summary() -> dict[str, Any]:
    """The fit's training set, against the bench's test set (what the report quotes)."""
    takes = training_takes()
    return {
        "sentences": len(TRAINING_SENTENCES),
        "recordings": len(takes),
        "voices": sorted({voice for _, voice, _ in takes}),
        "rates_wpm": sorted({rate for _, _, rate in takes}),
        "ridge": FIT_RIDGE,
        "test_sentences": len(SENTENCES),
        "train_test_overlap": len(set(TRAINING_SENTENCES) & set(SENTENCES)),
    }


def fit_weights(ridge: float = FIT_RIDGE) -> FloatArray:
    """Ridge regression of the phoneme-derived opening on the analyser's features, over
    ``training_takes()`` (the bench's sentences are not among them)."""
    rows, targets = [], []
    for text, voice, rate in training_takes():
        spoken, samples = _speech(text, voice, rate)
        frames, _ = _analyse_timed(samples, 30.0)
        rows.append(np.array([f.features for f in frames]))
        targets.append(opening(mouth_track(spoken.phones, 30.0, len(frames))))
    a, y = np.vstack(rows), np.concatenate(targets)
    return np.asarray(np.linalg.solve(a.T @ a + ridge * np.eye(a.shape[1]), a.T @ y))


def run(args: argparse.Namespace) -> int:
    if args.fit:
        weights = fit_weights()
        print(json.dumps({"opening_weights": [round(float(w), 4) for w in weights]}))
        return 0
    report: dict[str, Any] = {
        "targets": TARGETS,
        "training": training_summary(),
        "synthetic": synthetic_figures(),
        "real": {},
    }
    data = find_shared_data(args.data_dir)
    for name in REAL_CLIPS + EXTRA_CLIPS:
        video = None if data is None else data / "video" / f"{name}.mp4"
        if video is not None and video.is_file():
            report["real"][name] = real_figures(video)
    if data is None:
        report["real_skipped"] = "no shared data (--data-dir or $INKFACE_SHARED_DATA)"
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_summary(report)
    return 0


def _print_summary(report: dict[str, Any]) -> None:
    rows = [("synthetic", report["synthetic"]), *report["real"].items()]
    print(f"{'speech':<20} {'frames':>6} {'corr':>6} {'offset ms':>9} {'cpu ms/frame':>12}")
    for name, r in rows:
        corr = "-" if r["correlation"] is None else f"{r['correlation']:.3f}"
        offset = "-" if r["offset_ms"] is None else f"{r['offset_ms']:.1f}"
        cpu = r["cpu_ms_per_frame"]["median"]
        print(f"{name:<20} {r['frames']:>6} {corr:>6} {offset:>9} {cpu:>12.3f}")
