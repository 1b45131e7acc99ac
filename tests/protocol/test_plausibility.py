"""Without a key: forged, replayed and corrupted datagrams that are well-formed can do only
bounded harm (docs/protocol.md 4.2, "Plausibility"; issue 22, "Without a key, anyone can
take the face"). Each test names what it did before the rules."""

from __future__ import annotations

import random

from session_pair import SessionPair, frames_received, walk

from inkface.protocol import (
    Datagram,
    DatagramImplausible,
    FrameReceived,
    SenderSessionConfig,
    StreamInfo,
    decode_datagram,
    encode_datagram,
)
from inkface.protocol._datagram import HeldFrame, KeyFrame

FPS = 30.0


def _held(seq: int, count: int = 8) -> bytes:
    """A forged 3-byte delta datagram: ``count`` held frames (8 bits), any seq."""
    return encode_datagram(Datagram(seq=seq % 128, frames=(HeldFrame(),) * count))


def _arrivals(pair: SessionPair, frames: int) -> list[tuple[float, bytes]]:
    sent = pair.push(walk(frames))
    return [(item.sent_at + pair.latency, item.data) for item in sent]


def _run(pair: SessionPair, arrivals: list[tuple[float, bytes]]) -> list[FrameReceived]:
    events = []
    for at, data in sorted(arrivals, key=lambda a: a[0]):
        events += pair.receiver.receive_datagram(data, at)
    pair.events += events
    return frames_received(events)


def _wrong_exact(pair: SessionPair, frames: list[FrameReceived]) -> int:
    """Frames marked exact whose codes are not what was sent at their clock."""
    truth = pair.frames_pushed
    return sum(
        1 for f in frames if f.exact and (f.clock >= len(truth) or f.codes != truth[f.clock][0])
    )


def test_one_forged_datagram_far_ahead_costs_no_frames() -> None:
    # was: a 3-byte datagram 60 sequence numbers ahead was taken as a gap of 60 lost
    # datagrams; the real ones after it were late: 2 s of frames, and a negative latency
    pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1))
    arrivals = _arrivals(pair, 180)
    arrivals.append((arrivals[50][0] + 0.001, _held(decode_datagram(arrivals[50][1]).seq + 60)))
    frames = _run(pair, arrivals)
    counters = pair.receiver.counters
    assert len(frames) == 180 and counters.lost == 0 and counters.implausible == 1
    assert min(f.latency_ms for f in frames) >= 0
    assert any(isinstance(e, DatagramImplausible) for e in pair.events)


def test_a_flood_of_forged_datagrams_keeps_lost_within_what_could_be_sent() -> None:
    # was: 2,000 forged 3-byte datagrams made `lost` thousands for 360 frames sent, the
    # latency went negative and most real frames were refused as late
    pair = SessionPair(SenderSessionConfig(key_interval=30, stream_id=1))
    arrivals = _arrivals(pair, 360)
    rng = random.Random(3)
    end = arrivals[-1][0]
    arrivals += [(rng.uniform(0.1, end), _held(rng.randrange(128))) for _ in range(2000)]
    frames = _run(pair, arrivals)
    counters = pair.receiver.counters
    assert counters.lost + counters.frames_decoded <= 360 * 1.25 + 16
    assert min(f.latency_ms for f in frames) > -300  # at most the horizon's slack ahead
    assert counters.implausible > 1500
    # each forged datagram that lands inside the horizon costs at most the slack's frames
    assert len({f.clock for f in frames if f.clock < 360}) > 0.5 * 360


def test_replays_of_a_few_seconds_ago_are_refused() -> None:
    # was: a copy of every datagram replayed 2-8 s later showed stale frames (those whose
    # sequence number wrapped to just ahead of the stream looked like the future)
    pair = SessionPair(SenderSessionConfig(stream_id=1))
    arrivals = _arrivals(pair, 600)
    rng = random.Random(5)
    replays = [(at + rng.uniform(2.0, 8.0), data) for at, data in arrivals]
    frames = _run(pair, arrivals + [r for r in replays if r[0] < arrivals[-1][0]])
    assert pair.receiver.counters.implausible > 0
    assert len(frames) >= 0.9 * 600
    assert _wrong_exact(pair, frames) <= 0.05 * 600


def test_a_forged_key_from_the_future_does_not_make_the_latency_negative() -> None:
    # was: any key datagram re-anchored the latency estimate: a timestamp 5 s ahead made
    # every latency after it about -5 s until the next key
    pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1), latency=0.02)
    arrivals = _arrivals(pair, 90)
    at, data = arrivals[41]
    stream = StreamInfo(1, 3000, 41, (round(at * 1000) + 5000) % 65536)  # 5 s ahead
    key = KeyFrame(True, pair.frames_pushed[41][0])
    arrivals[41] = (at, encode_datagram(Datagram(decode_datagram(data).seq, (key,), stream)))
    frames = _run(pair, arrivals)
    assert min(f.latency_ms for f in frames) >= 0


def test_a_key_far_behind_is_refused_while_the_stream_is_live() -> None:
    # was: a key datagram of the same stream more than 256 frames behind (a replay of
    # 9 s ago) was taken as a restart: the stream jumped back 9 s
    pair = SessionPair(SenderSessionConfig(key_interval=30, stream_id=1))
    arrivals = _arrivals(pair, 900)
    old_key = next(d for _, d in arrivals[:10] if decode_datagram(d).is_key)
    arrivals.append((arrivals[800][0] + 0.001, old_key))  # 16 keys later: not a known one
    frames = _run(pair, arrivals)
    assert pair.receiver.counters.restarts == 0 and pair.receiver.counters.implausible == 1
    assert [f.clock for f in frames] == list(range(900))


def test_a_delta_with_more_frames_than_the_keys_is_refused() -> None:
    # was: a forged in-sequence datagram of 8 held frames moved the frame clock 7 frames
    # past the sender's, and every key datagram after it was "late"
    pair = SessionPair(SenderSessionConfig(key_interval=30, stream_id=1))
    arrivals = _arrivals(pair, 120)
    seq = decode_datagram(arrivals[10][1]).seq
    arrivals.insert(10, (arrivals[10][0] - 0.001, _held(seq)))
    frames = _run(pair, arrivals)
    counters = pair.receiver.counters
    assert counters.implausible == 1 and counters.late == 0
    assert [f.clock for f in frames] == list(range(120))


def test_a_sender_faster_than_its_rate_still_decodes_everything() -> None:
    # inkface play --speed 0: every datagram comes before its time, in sequence
    for wary in (False, True):
        pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1))
        sent = pair.push(walk(100))
        receiver = pair.receiver
        events = []
        for i, item in enumerate(sent):
            events += receiver.receive_datagram(item.data, 1.0 + i * 1e-4)
            if wary and i == 5:  # something implausible came: early datagrams wait
                events += receiver.receive_datagram(_held(item.index + 40), 1.0 + i * 1e-4)
        events += receiver.poll(1.5)
        assert [f.clock for f in frames_received(events)] == list(range(100)), wary
