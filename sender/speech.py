"""Speech synthesis with espeak-ng: the audio and, from the same run, each phoneme's time.

This file knows the espeak-ng library's C interface (through ``ctypes``) and nothing about
mouths, frames or files; ``sender.visemes`` turns the phones into mouth parameters.

Where the timing comes from, and why this way: the library (``libespeak-ng.so.1``) is run
in its synchronous mode with ``espeakINITIALIZE_PHONEME_EVENTS``; its synth callback
receives the audio in chunks together with a list of events, and every
``espeakEVENT_PHONEME`` event carries the phoneme's mnemonic (``h``, ``@``, ``l``, ``oU``,
the ``espeak-ng -x`` alphabet) and the number of the audio sample where it starts
(``sample``). The times therefore come from the very synthesis whose samples we keep:
they cannot drift from the audio, whatever ``--rate`` or voice. The alternatives are
worse: ``espeak-ng --pho`` writes timed phonemes only for MBROLA voices (it needs the
``mbrola`` program and a voice database, and times MBROLA's audio, not espeak-ng's), and
``-x``/``-X`` print the phonemes without any timing.

The library is a process-wide singleton (one ``espeak_Initialize``); ``synthesise`` holds
a lock around it, so threads take turns.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface.protocol import InkfaceError

__all__ = [
    "DEFAULT_RATE_WPM",
    "DEFAULT_VOICE",
    "Phone",
    "Speech",
    "SpeechError",
    "synthesise",
]

DEFAULT_VOICE = "en-us"
DEFAULT_RATE_WPM = 175
RATE_LIMITS_WPM = (80, 450)
"""espeak-ng's own range for ``espeakRATE``."""
TEXT_LIMIT = 20_000
"""Characters of text one call synthesises (about 20 minutes of speech)."""

_LIBRARY_NAMES = ("libespeak-ng.so.1", "espeak-ng")
_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_PHONEME_EVENTS = 0x0001
_INITIALIZE_DONT_EXIT = 0x8000
_POS_CHARACTER = 1
_CHARS_UTF8 = 1
_PARAMETER_RATE = 1
_EVENT_LIST_TERMINATED = 0
_EVENT_PHONEME = 7


class SpeechError(InkfaceError):
    """espeak-ng is missing, or refused the voice, the rate or the text."""


@dataclass(frozen=True, slots=True)
class Phone:
    """One phoneme of the synthesised speech, timed in the audio."""

    name: str
    """espeak-ng's mnemonic (``espeak-ng -x`` alphabet): ``m``, ``aI``, ``_`` (a pause)."""
    start_s: float
    """Where it starts in the audio, seconds."""
    end_s: float
    """Where the next phone starts (the end of the audio for the last), seconds."""


@dataclass(frozen=True, slots=True, eq=False)
class Speech:
    """Synthesised speech: mono samples and the phones in them."""

    text: str
    voice: str
    rate_wpm: int
    sample_rate: int
    """Samples per second (22050 for espeak-ng's voices)."""
    samples: npt.NDArray[np.float32]
    """(N,) mono audio in -1..1."""
    phones: tuple[Phone, ...]

    @property
    def duration_s(self) -> float:
        return len(self.samples) / self.sample_rate


class _Event(ctypes.Structure):
    """``espeak_EVENT`` (speak_lib.h); ``id`` is the union, read as ``char string[8]``."""

    _fields_ = (
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", ctypes.c_char * 8),
    )


class _VoiceSpec(ctypes.Structure):
    """``espeak_VOICE`` (speak_lib.h): what ``espeak_SetVoiceByProperties`` matches."""

    _fields_ = (
        ("name", ctypes.c_char_p),
        ("languages", ctypes.c_char_p),
        ("identifier", ctypes.c_char_p),
        ("gender", ctypes.c_ubyte),
        ("age", ctypes.c_ubyte),
        ("variant", ctypes.c_ubyte),
        ("xx1", ctypes.c_ubyte),
        ("score", ctypes.c_int),
        ("spare", ctypes.c_void_p),
    )


_Callback = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event)
)


class _Collector:
    """What the synth callback hands over: audio chunks and (name, sample) phonemes."""

    def __init__(self) -> None:
        self.chunks: list[npt.NDArray[np.int16]] = []
        self.phonemes: list[tuple[str, int]] = []

    def __call__(self, wav: Any, count: int, events: Any) -> int:
        if count > 0 and wav:
            self.chunks.append(np.ctypeslib.as_array(wav, shape=(count,)).copy())
        index = 0
        while events[index].type != _EVENT_LIST_TERMINATED:
            event = events[index]
            if event.type == _EVENT_PHONEME:
                name = bytes(event.id).split(b"\0")[0].decode("utf-8", "replace")
                self.phonemes.append((name, int(event.sample)))
            index += 1
        return 0  # go on


class _Engine:
    """The loaded, initialised library (one per process)."""

    def __init__(self) -> None:
        self.lib = _load_library()
        self.lib.espeak_Synth.argtypes = (
            ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int, ctypes.c_uint,
            ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p,
        )  # fmt: skip
        self.lib.espeak_SetVoiceByName.argtypes = (ctypes.c_char_p,)
        self.lib.espeak_SetParameter.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_int)
        options = _INITIALIZE_PHONEME_EVENTS | _INITIALIZE_DONT_EXIT
        rate = int(self.lib.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, None, options))
        if rate <= 0:
            raise SpeechError("espeak-ng did not initialise (is espeak-ng-data installed?)")
        self.sample_rate = rate
        self.collector = _Collector()
        self.callback = _Callback(self._forward)  # kept: the library holds the pointer
        self.lib.espeak_SetSynthCallback(self.callback)

    def _forward(self, wav: Any, count: int, events: Any) -> int:
        return self.collector(wav, count, events)

    def set_voice(self, voice: str) -> None:
        """By name or file (``en-us``, ``gmw/en``), else by language (``en-gb``)."""
        encoded = voice.encode("utf-8")
        if self.lib.espeak_SetVoiceByName(encoded) == 0:
            return
        spec = _VoiceSpec(None, encoded, None, 0, 0, 0, 0, 0, None)
        if not voice or self.lib.espeak_SetVoiceByProperties(ctypes.byref(spec)) != 0:
            raise SpeechError(f"espeak-ng has no voice {voice!r} (list them: espeak-ng --voices)")

    def speak(self, text: str, voice: str, rate_wpm: int) -> _Collector:
        self.set_voice(voice)
        self.lib.espeak_SetParameter(_PARAMETER_RATE, int(rate_wpm), 0)
        self.collector = _Collector()
        data = text.encode("utf-8") + b"\0"
        status = self.lib.espeak_Synth(
            data, len(data), 0, _POS_CHARACTER, 0, _CHARS_UTF8, None, None
        )
        self.lib.espeak_Synchronize()
        if status != 0:
            raise SpeechError(f"espeak-ng could not synthesise the text (error {status})")
        return self.collector


def _load_library() -> Any:
    names = [*_LIBRARY_NAMES]
    found = ctypes.util.find_library("espeak-ng")
    if found:
        names.append(found)
    for name in names:
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    raise SpeechError(
        "espeak-ng's library (libespeak-ng.so.1) is not installed: sudo apt-get install espeak-ng"
    )


_ENGINE: _Engine | None = None
_LOCK = threading.Lock()


def _engine() -> _Engine:
    global _ENGINE
    if _ENGINE is None:
        _ENGINE = _Engine()
    return _ENGINE


def synthesise(text: str, voice: str = DEFAULT_VOICE, rate_wpm: int = DEFAULT_RATE_WPM) -> Speech:
    """Speak ``text`` with espeak-ng: the audio and its timed phones.

    voice: an espeak-ng voice name (``en-us``, ``en-gb``, ``de``...). rate_wpm: words per
    minute, 80..450. SpeechError for an empty or too long text, an unknown voice, a rate
    out of range, or no espeak-ng.
    """
    _check_request(text, rate_wpm)
    with _LOCK:
        engine = _engine()
        collected = engine.speak(text, voice, rate_wpm)
        sample_rate = engine.sample_rate
    pcm = np.concatenate(collected.chunks) if collected.chunks else np.zeros(0, np.int16)
    samples = (pcm.astype(np.float32) / 32768.0).astype(np.float32)
    if not len(samples):
        raise SpeechError(f"espeak-ng made no sound of {_quoted(text)}")
    phones = _with_closures(
        _timed_phones(collected.phonemes, sample_rate, len(samples)), samples, sample_rate
    )
    return Speech(text, voice, int(rate_wpm), sample_rate, samples, phones)


def _check_request(text: str, rate_wpm: int) -> None:
    if not text.strip():
        raise SpeechError("nothing to say: the text is empty")
    if len(text) > TEXT_LIMIT:
        raise SpeechError(f"the text is {len(text)} characters, the limit is {TEXT_LIMIT}")
    low, high = RATE_LIMITS_WPM
    if not low <= rate_wpm <= high:
        raise SpeechError(f"--rate {rate_wpm} words per minute must be in {low}..{high}")


def _timed_phones(
    phonemes: list[tuple[str, int]], sample_rate: int, total: int
) -> tuple[Phone, ...]:
    """(name, start sample) events -> Phones ending where the next starts."""
    ordered = [(name, min(max(sample, 0), total)) for name, sample in phonemes if name]
    ordered.sort(key=lambda item: item[1])
    phones = []
    for index, (name, start) in enumerate(ordered):
        end = ordered[index + 1][1] if index + 1 < len(ordered) else total
        phones.append(Phone(name, start / sample_rate, end / sample_rate))
    return tuple(phone for phone in phones if phone.end_s > phone.start_s)


VOICELESS_STOPS = frozenset({"p", "t", "k", "tS", "t#", "c"})
"""Phonemes whose event marks the burst: espeak-ng writes their closure as silence first."""
_CLOSURE_LIMIT_S = 0.09
_SILENT = 1e-4


def _with_closures(
    phones: tuple[Phone, ...], samples: npt.NDArray[np.float32], sample_rate: int
) -> tuple[Phone, ...]:
    """Each voiceless stop starting where its closure does.

    espeak-ng's phoneme event for p, t, k comes at the burst; the closure before it is
    the run of silent samples the synthesiser wrote just before (about 40 ms at 175
    words a minute). That silence belongs to the stop (the lips or tongue are shut),
    not to the phone before, so the stop is moved to start there (at most
    ``_CLOSURE_LIMIT_S`` earlier, and never before the previous phone's middle).
    """
    moved = list(phones)
    for index in range(1, len(moved)):
        phone, before = moved[index], moved[index - 1]
        if phone.name not in VOICELESS_STOPS:
            continue
        start = int(round(phone.start_s * sample_rate))
        earliest = max(
            int((before.start_s + before.end_s) / 2 * sample_rate),
            start - int(_CLOSURE_LIMIT_S * sample_rate),
        )
        cut = start
        while cut > earliest and abs(samples[cut - 1]) < _SILENT:
            cut -= 1
        if cut < start:
            at = cut / sample_rate
            moved[index - 1] = Phone(before.name, before.start_s, at)
            moved[index] = Phone(phone.name, at, phone.end_s)
    return tuple(moved)


def _quoted(text: str) -> str:
    return repr(text if len(text) <= 40 else text[:37] + "...")
