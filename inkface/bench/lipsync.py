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
(and d20, the one other clip whose track carries speech), against the mouth opening the
face tracker measures on the same video (``inkface.tracking.track_video``), over the
frames it tracked; the same figures, plus ``audio_peak`` (largest sample). A track that
is digital silence (peak 0: d3, d18 and d19 as shared) has no correlation to give:
``correlation`` and ``offset_ms`` are null and ``note`` says so.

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
)
REAL_CLIPS = ("liveportrait_d3", "liveportrait_d18", "liveportrait_d19", "liveportrait_d20")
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
        figures["note"] = "the audio track is digital silence: no speech to follow"
    return figures


def fit_weights(ridge: float = 10.0) -> FloatArray:
    """Ridge regression of the phoneme-derived opening on the analyser's features."""
    rows, targets = [], []
    voices, rates = ("en-us", "en-gb"), (150, 175, 210)
    for index, text in enumerate(TRAINING_SENTENCES):
        spoken, samples = _speech(text, voices[index % 2], rates[index % 3])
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
    report: dict[str, Any] = {"targets": TARGETS, "synthetic": synthetic_figures(), "real": {}}
    data = find_shared_data(args.data_dir)
    for name in REAL_CLIPS:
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
