"""espeak-ng speech with its phone timing, visemes with coarticulation, blinks, and the
causal voice analyser (real espeak-ng, real PyAV)."""

from __future__ import annotations

import time
import wave
from pathlib import Path

import numpy as np
import pytest

from inkface.sender.audio_source import RATE_HZ, AudioError, open_audio, resample
from inkface.sender.blinks import eyelid_track
from inkface.sender.speech import SpeechError, synthesise
from inkface.sender.visemes import mouth_track, opening, viseme_of, viseme_track
from inkface.sender.voice import VoiceAnalyser, analyse


def test_speech_has_timed_phones_inside_its_audio() -> None:
    speech = synthesise("Bob made my map.")
    names = [p.name for p in speech.phones]
    assert names.count("m") >= 3 and "b" in names
    starts = [p.start_s for p in speech.phones]
    assert starts == sorted(starts) and speech.phones[-1].end_s <= speech.duration_s + 1e-9


def test_speech_refuses_bad_requests_in_one_line() -> None:
    with pytest.raises(SpeechError, match="no voice 'xx-nope'"):
        synthesise("hi", voice="xx-nope")
    with pytest.raises(SpeechError, match="--rate 5 words per minute must be in 80..450"):
        synthesise("hi", rate_wpm=5)
    with pytest.raises(SpeechError, match="empty"):
        synthesise("  ")


def test_mouth_closes_on_bilabials_and_opens_on_vowels_smoothly() -> None:
    speech = synthesise("Bob made my map.")
    frames = int(speech.duration_s * 30)
    mouth = mouth_track(speech.phones, 30, frames)
    letters = viseme_track(speech.phones, 30, frames)
    lips = opening(mouth)
    closed = [lips[k] for k, v in enumerate(letters) if v == "A"]
    wide = [lips[k] for k, v in enumerate(letters) if v == "D"]
    assert np.median(closed) < 0.2 and min(closed) < 0.16 and max(wide) > 0.5
    assert np.abs(np.diff(lips)).max() < 0.35  # no jump from closed to wide in one frame
    assert viseme_of("aI") == ("D", "B") and viseme_of("m") == ("A",)


def test_blinks_are_natural_and_repeatable() -> None:
    lids = eyelid_track(30 * 60, 30, seed=3)
    starts = np.flatnonzero((lids[1:] < 0.05) & (lids[:-1] >= 0.05))
    assert 8 <= len(starts) <= 30  # about 17 a minute
    assert np.array_equal(lids, eyelid_track(30 * 60, 30, seed=3))


def test_analyser_is_causal_cheap_and_follows_speech() -> None:
    speech = synthesise("Father wants to go home.")
    samples = resample(speech.samples, speech.sample_rate, RATE_HZ)
    analyser = VoiceAnalyser(RATE_HZ)
    frames = []
    start = time.process_time()
    for block in np.array_split(samples, 97):  # odd block sizes: frames still on time
        frames += analyser.push(block)
    cpu_ms = (time.process_time() - start) * 1000 / len(frames)
    assert len(frames) == int(len(samples) * 30 / RATE_HZ)
    assert cpu_ms < 2.0
    truth = opening(mouth_track(speech.phones, 30, len(frames)))
    estimate = np.array([f.opening for f in frames])
    assert np.corrcoef(estimate, truth)[0, 1] > 0.5
    # causal: the first frames do not change when later audio changes
    early = analyse(samples[: RATE_HZ // 2], RATE_HZ)
    assert [f.mouth for f in early] == [f.mouth for f in frames[: len(early)]]


def test_audio_from_a_missing_file_or_device_is_one_line() -> None:
    with pytest.raises(AudioError, match="no such file"):
        open_audio("missing.wav")
    with pytest.raises(AudioError, match="audio device|voice extra"):
        open_audio("no-such-device-here")


def test_voice_feed_plays_a_file_in_real_time_and_keeps_the_newest_frame(
    tmp_path: Path,
) -> None:
    from inkface.sender._send_voice import STALE_S, VoiceFeed

    speech = synthesise("Hello there, my friend.")
    wav = tmp_path / "hello.wav"
    with wave.open(str(wav), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(speech.sample_rate)
        out.writeframes((speech.samples * 32767).astype("<i2").tobytes())
    feed = VoiceFeed(str(wav), 30.0)
    assert feed.paced and not feed.live and feed.latest(time.time()) is None
    began = time.monotonic()
    feed.start()
    time.sleep(0.5)
    newest = feed.latest(time.time())
    assert newest is not None and 6 <= newest.index <= 20  # about 15 frames in 0.5 s
    assert 0.0 <= newest.level <= 1.0
    time.sleep(speech.duration_s + STALE_S + 0.2 - (time.monotonic() - began))
    assert feed.latest(time.time()) is None  # the file ended: no voice, not a frozen one
    feed.close()
