"""Session layer through an in-memory pair: send frames, apply a fault, expect events."""

from __future__ import annotations

import hashlib
import hmac
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from session_pair import NEUTRAL_CODES, Faults, SessionPair, frames_received, lost_count, walk

from inkface.protocol import (
    KIND_FAP,
    REFRESH_CYCLE,
    DatagramHeader,
    DatagramMalformed,
    DuplicateDropped,
    FrameReceived,
    FramesLost,
    LateDropped,
    ProtocolError,
    RawDatagram,
    ReceiverSession,
    ReceiverSessionConfig,
    SenderSession,
    SenderSessionConfig,
    StreamInfo,
    StreamRestarted,
    StreamStarted,
    decode_datagram,
    join_datagram,
)


def check_truthful(pair: SessionPair, base: int = 0) -> list[FrameReceived]:
    """Frames come in increasing clock order, each at its own clock with its tracked flag;
    every frame marked exact is exactly what was sent (an approximate one, after a loss
    and before the refresh slots renewed every parameter, may differ in its codes)."""
    frames = frames_received(pair.events)
    clocks = [f.clock for f in frames]
    assert clocks == sorted(set(clocks)), "frames out of order or repeated"
    for frame in frames:
        codes, tracked = pair.frames_pushed[frame.clock - base]
        assert frame.tracked == tracked, frame.clock
        if frame.exact:
            assert frame.codes == codes, frame.clock
    return frames


def exact_clocks(frames: list[FrameReceived]) -> list[int]:
    return [f.clock for f in frames if f.exact]


def test_clean_stream_decodes_every_frame_in_order() -> None:
    pair = SessionPair()
    frames = walk(100)
    events = pair.run(frames)
    assert isinstance(events[0], StreamStarted)
    assert events[0] == StreamStarted(stream_id=1, fps=30.0, clock=0)
    got = check_truthful(pair)
    assert [f.clock for f in got] == list(range(100))
    counters = pair.receiver.counters
    assert counters.datagrams == 100
    assert counters.frames_decoded == 100
    assert (counters.lost, counters.duplicates, counters.late, counters.malformed) == (0, 0, 0, 0)
    assert pair.sender.counters.key_datagrams == 5  # 0, 1 (startup), then clocks 31, 61, 91


@pytest.mark.parametrize("per_datagram", [1, 2, 3, 8])
def test_several_frames_per_datagram(per_datagram: int) -> None:
    pair = SessionPair(SenderSessionConfig(frames_per_datagram=per_datagram, stream_id=3))
    pair.run(walk(61, untracked_rate=0.2))
    got = check_truthful(pair)
    assert len(got) == 61
    assert pair.receiver.counters.datagrams == math.ceil(61 / per_datagram)


def test_untracked_frames_hold_the_previous_codes() -> None:
    pair = SessionPair()
    moved = tuple(c + 1 for c in NEUTRAL_CODES)
    pair.run([((0,) * 10, False), (moved, True), ((9,) * 10, False), ((9,) * 10, False)])
    got = check_truthful(pair)
    assert [(f.codes, f.tracked) for f in got] == [
        (NEUTRAL_CODES, False),
        (moved, True),
        (moved, False),
        (moved, False),
    ]


def test_lost_delta_datagram_loses_only_its_frames_and_the_next_key_makes_all_exact() -> None:
    pair = SessionPair(SenderSessionConfig(key_interval=10, stream_id=1))
    sent = pair.push(walk(40))
    keys = [s.index for s in sent if decode_datagram(s.data).is_key]
    assert keys == [0, 1, 11, 21, 31]
    events = pair.deliver(sent, Faults(drop={5}))
    assert FramesLost(first_clock=5, count=1) in events
    got = check_truthful(pair)
    assert [f.clock for f in got] == [*range(5), *range(6, 40)]
    assert exact_clocks(got) == [*range(5), *range(11, 40)]  # 6..10: approximate
    assert pair.receiver.counters.lost == 1
    assert pair.receiver.counters.approximate == 5


def test_refresh_slots_make_every_parameter_exact_within_one_cycle() -> None:
    """No key for a long time: ten delta datagrams after the loss renew all ten codes."""
    pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1))
    sent = pair.push(walk(60))
    events = pair.deliver(sent, Faults(drop={20}))
    assert FramesLost(first_clock=20, count=1) in events
    got = check_truthful(pair)
    assert len(got) == 59
    # datagrams 21..25 refresh parameters 5..9, 32..36 parameters 0..4: exact again at 36
    assert exact_clocks(got) == [*range(20), *range(36, 60)]
    approximate = [f for f in got if not f.exact]
    sent_codes = [pair.frames_pushed[f.clock][0] for f in approximate]
    worst = max(
        max(abs(a - b) for a, b in zip(f.codes, c, strict=True))
        for f, c in zip(approximate, sent_codes, strict=True)
    )
    assert 0 < worst <= 3  # off by the lost frame's change (the walk moves <= 3 codes a frame)
    assert not pair.receiver.synchronised or got[-1].exact


def test_every_single_loss_costs_its_own_frames_and_at_most_one_refresh_cycle() -> None:
    for per_datagram in (1, 2, 3):
        pair = SessionPair(
            SenderSessionConfig(key_interval=1000, frames_per_datagram=per_datagram, stream_id=1)
        )
        sent = pair.push(walk(120))
        for drop in range(2, len(sent) - 12):
            pair.receiver = ReceiverSession()
            pair.events = []
            pair.deliver(sent, Faults(drop={drop}))
            check_truthful(pair)
            counters = pair.receiver.counters
            assert counters.lost == sent[drop].count
            assert counters.approximate <= REFRESH_CYCLE * per_datagram
            assert counters.frames_decoded + counters.lost == 120


def test_duplicates_are_dropped_and_counted() -> None:
    pair = SessionPair()
    sent = pair.push(walk(50))
    events = pair.deliver(sent, Faults(duplicate=set(range(50))))
    got = check_truthful(pair)
    assert len(got) == 50
    assert sum(isinstance(e, DuplicateDropped) for e in events) == 50
    assert pair.receiver.counters.duplicates == 50


def test_reordered_datagrams_wait_for_the_missing_one_within_the_window() -> None:
    pair = SessionPair(receiver=ReceiverSessionConfig(reorder_s=0.1))
    sent = pair.push(walk(60))
    # datagram 20 arrives after 21 and 22 (delayed by 2.5 frame periods): no loss
    events = pair.deliver(sent, Faults(delay={20: 2.5 / 30}))
    got = check_truthful(pair)
    assert len(got) == 60 and all(f.exact for f in got)
    assert lost_count(events) == 0
    assert pair.receiver.counters.late == 0


def test_a_reordered_datagram_repairs_the_codes_when_it_comes() -> None:
    """Default: no waiting. 21 and 22 are shown at once (approximate), 20 is never shown,
    and when it comes the codes are exact again without waiting for the refresh slots."""
    pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1))
    sent = pair.push(walk(60))
    events = pair.deliver(sent, Faults(delay={20: 2.5 / 30}))
    got = check_truthful(pair)
    assert FramesLost(first_clock=20, count=1) in events
    assert [f.clock for f in got if not f.exact] == [21, 22]
    assert len(got) == 59
    counters = pair.receiver.counters
    assert (counters.lost, counters.repaired, counters.late) == (1, 1, 0)


def test_repair_after_several_gaps_and_a_refresh_in_between() -> None:
    pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1))
    sent = pair.push(walk(80))
    # 20 and 24 arrive late (after 26 and 27); 21..23 refresh parameters 5..7 meanwhile
    pair.deliver(sent, Faults(delay={20: 0.2, 24: 0.1}))
    got = check_truthful(pair)
    assert pair.receiver.counters.repaired == 2
    late_done = max(f.clock for f in got if not f.exact)
    assert late_done < 28 and all(f.exact for f in got if f.clock > late_done)


def test_a_datagram_that_comes_after_the_next_key_is_late() -> None:
    pair = SessionPair(SenderSessionConfig(key_interval=10, stream_id=1))
    sent = pair.push(walk(30))
    # datagram 10 (clock 10) arrives after the key datagram 11
    events = pair.deliver(sent, Faults(delay={10: 1.5 / 30}))
    assert FramesLost(first_clock=10, count=1) in events
    assert LateDropped(seq=10) in events
    assert events.index(FramesLost(10, 1)) < events.index(LateDropped(10))
    check_truthful(pair)


def test_sequence_numbers_wrap_around() -> None:
    pair = SessionPair(SenderSessionConfig(first_seq=120, first_clock=(1 << 24) - 50, stream_id=9))
    frames = walk(1000, seed=4, untracked_rate=0.05)
    sent = pair.push(frames)
    assert len({decode_datagram(s.data).seq for s in sent}) == 128
    pair.deliver(sent, Faults(loss_rate=0.02, duplicate_rate=0.02, reorder_rate=0.05, seed=2))
    base = (1 << 24) - 50
    got = check_truthful(pair, base)
    assert got[0].clock >= base
    assert got[-1].clock > 1 << 24  # the extended clock does not wrap
    assert sum(f.exact for f in got) > 0.7 * len(got)  # 2 % loss, each up to 16 inexact


def test_sender_restart_is_reported() -> None:
    pair = SessionPair()
    pair.run(walk(20))
    pair.sender.restart(stream_id=77)
    events = pair.run(walk(20, seed=1), start=20 / 30)
    restarted = [e for e in events if isinstance(e, StreamRestarted)]
    assert restarted == [StreamRestarted(stream_id=77, fps=30.0, clock=20, previous_stream_id=1)]
    check_truthful(pair)
    assert len(frames_received(pair.events)) == 40
    assert pair.receiver.counters.restarts == 1


def test_new_sender_process_with_the_same_stream_id() -> None:
    """A restarted process (clock back at 0) that drew the same id is still a restart."""
    pair = SessionPair(SenderSessionConfig(stream_id=5))
    pair.run(walk(600))
    fresh = SenderSession(SenderSessionConfig(stream_id=5))
    events = []
    for i, (codes, tracked) in enumerate(walk(40, seed=2)):
        for data in fresh.push(np.array(codes), tracked, 100.0 + i / 30):
            events += pair.receiver.receive_datagram(data, 100.0 + i / 30 + 0.005)
    assert any(isinstance(e, StreamRestarted) for e in events)
    assert len(frames_received(events)) == 40


def test_receiver_that_joins_late_starts_at_a_key() -> None:
    pair = SessionPair(SenderSessionConfig(key_interval=10, stream_id=1))
    sent = pair.push(walk(40))
    events = pair.deliver(sent[5:])  # datagrams 5..10 are deltas before the key at 11
    assert events[0] == StreamStarted(stream_id=1, fps=30.0, clock=11)
    assert events[1] == FramesLost(first_clock=None, count=6)
    got = check_truthful(pair)
    assert got[0].clock == 11 and len(got) == 29


def test_delta_that_overtakes_the_first_key_is_decoded_after_it() -> None:
    pair = SessionPair(receiver=ReceiverSessionConfig(reorder_s=0.1))
    sent = pair.push(walk(10))
    events = pair.deliver(sent, Faults(delay={0: 0.08, 1: 0.08}))  # both startup keys late
    assert lost_count(events) == 0
    assert len(check_truthful(pair)) == 10


def test_malformed_datagrams_change_nothing() -> None:
    pair = SessionPair()
    sent = pair.push(walk(30))
    receiver = pair.receiver
    events = []
    for item in sent:
        events += receiver.receive_datagram(b"\xff" + item.data[1:], item.sent_at)
        events += receiver.receive_datagram(item.data[:1], item.sent_at)
        events += receiver.receive_datagram(item.data, item.sent_at)
    pair.events = events
    assert len(check_truthful(pair)) == 30
    malformed = [e for e in events if isinstance(e, DatagramMalformed)]
    assert len(malformed) == 60
    assert "field version is 3" in malformed[0].reason
    assert receiver.counters.malformed == 60 and receiver.counters.datagrams == 90


def test_too_many_waiting_datagrams_give_the_gap_up() -> None:
    pair = SessionPair(
        SenderSessionConfig(key_interval=60, stream_id=1),
        ReceiverSessionConfig(max_pending=4, reorder_s=10.0),
    )
    sent = pair.push(walk(100))
    events = pair.deliver(sent, Faults(drop={10}))
    got = check_truthful(pair)
    assert [f.clock for f in got] == [*range(10), *range(11, 100)]
    assert FramesLost(first_clock=10, count=1) in events
    # given up when the fifth datagram after the gap (clock 15) arrived
    assert (
        events.index(FramesLost(10, 1))
        == [i for i, e in enumerate(events) if isinstance(e, FrameReceived) and e.clock == 11][0]
        - 1
    )


def test_a_gap_is_given_up_after_the_reordering_window() -> None:
    pair = SessionPair(
        SenderSessionConfig(key_interval=1000, stream_id=1), ReceiverSessionConfig(reorder_s=0.05)
    )
    sent = pair.push(walk(14))
    receiver = pair.receiver
    for item in sent[:10]:
        receiver.receive_datagram(item.data, item.sent_at)
    assert receiver.receive_datagram(sent[11].data, 1.0) == []  # 10 is missing: 11 waits
    assert receiver.poll(1.04) == []
    events = receiver.poll(1.06)
    assert events[0] == FramesLost(first_clock=10, count=1)
    assert [e.clock for e in frames_received(events)] == [11]
    assert not frames_received(events)[0].exact
    assert receiver.receive_datagram(sent[10].data, 1.07) == []  # late, but it repairs
    assert receiver.counters.repaired == 1
    assert frames_received(receiver.receive_datagram(sent[12].data, 1.08))[0].exact


def test_long_outage_of_exactly_one_sequence_cycle_never_misdecodes() -> None:
    """128 lost datagrams bring the same sequence number back: the time that passed does
    not agree with it, so the deltas wait for the next key datagram."""
    pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1))
    sent = pair.push(walk(400))
    events = pair.deliver(sent, Faults(drop=set(range(50, 178))))
    got = check_truthful(pair)
    assert [f.clock for f in got] == list(range(50))  # no key after the outage: nothing decodes
    assert not any(isinstance(e, FrameReceived) and e.clock >= 50 for e in events)


def test_after_a_long_outage_the_next_key_datagram_counts_what_was_lost() -> None:
    pair = SessionPair(SenderSessionConfig(key_interval=100, stream_id=1))
    sent = pair.push(walk(400))
    events = pair.deliver(sent, Faults(drop=set(range(50, 178))))
    got = check_truthful(pair)
    first_key_after = next(s.first_clock for s in sent[178:] if decode_datagram(s.data).is_key)
    assert FramesLost(first_clock=50, count=first_key_after - 50) in events
    assert [f.clock for f in got] == [*range(50), *range(first_key_after, 400)]
    assert all(f.exact for f in got)


def test_a_sender_that_pauses_goes_on_where_it_stopped() -> None:
    """1.5 s without datagrams and nothing lost (a stalled camera): the time that passed
    agrees with the next sequence number, so decoding goes on at once, exactly."""
    pair = SessionPair(SenderSessionConfig(key_interval=1000, stream_id=1))
    first = pair.push(walk(40))
    later = pair.push(walk(40, seed=1), start=1.5)
    pair.deliver(first + later)
    got = check_truthful(pair)
    assert [f.clock for f in got] == list(range(80)) and all(f.exact for f in got)
    assert pair.receiver.counters.lost == 0


def test_latency_estimate_on_one_clock() -> None:
    pair = SessionPair(latency=0.040)
    sent = pair.push(walk(90), start=1234.5)
    events = pair.deliver(sent)
    latencies = [f.latency_ms for f in frames_received(events)]
    assert latencies == pytest.approx([40.0] * 90, abs=1.5)


def test_latency_includes_waiting_for_a_reordered_datagram() -> None:
    pair = SessionPair(receiver=ReceiverSessionConfig(reorder_s=0.2), latency=0.010)
    sent = pair.push(walk(10))
    events = pair.deliver(sent, Faults(delay={4: 0.1}))
    by_clock = {f.clock: f.latency_ms for f in frames_received(events)}
    assert by_clock[3] == pytest.approx(10, abs=1.5)
    assert by_clock[4] == pytest.approx(110, abs=1.5)
    assert by_clock[5] == pytest.approx(110 - 1000 / 30, abs=1.5)


def test_authenticated_stream() -> None:
    key = b"k" * 16

    def sign(data: bytes) -> bytes:
        return hmac.new(key, data, hashlib.sha256).digest()[:4]

    def verify(data: bytes, tag: bytes) -> bool:
        return hmac.compare_digest(sign(data), tag)

    sender = SenderSession(SenderSessionConfig(stream_id=1), authenticator=sign)
    receiver = ReceiverSession(verifier=verify)
    plain = SenderSession(SenderSessionConfig(stream_id=1))
    events = []
    for i, (codes, tracked) in enumerate(walk(20)):
        for data in sender.push(np.array(codes), tracked, i / 30):
            assert data[0] & 0x08
            tampered = data[:-5] + bytes([data[-5] ^ 1]) + data[-4:]
            events += receiver.receive_datagram(tampered, i / 30)
            events += receiver.receive_datagram(data, i / 30)
        for data in plain.push(np.array(codes), tracked, i / 30):
            events += receiver.receive_datagram(data, i / 30)
    assert len(frames_received(events)) == 20
    assert receiver.counters.unauthenticated == 40
    reasons = [e.reason for e in events if isinstance(e, DatagramMalformed)]
    assert any("does not match" in r for r in reasons)
    assert any("requires an auth tag" in r for r in reasons)


def test_other_payload_kinds_through_a_body_decoder() -> None:
    def decode(raw: RawDatagram) -> list[tuple[tuple[int, ...], bool]]:
        return [(tuple(raw.body[:10]), True)] * raw.header.count

    receiver = ReceiverSession(body_decoders={KIND_FAP: decode})
    stream = StreamInfo(stream_id=4, fps_centi=1000, clock=0, timestamp_ms=0)
    header = DatagramHeader(kind=KIND_FAP, auth=False, key=True, count=2, seq=0)
    data = join_datagram(RawDatagram(header, stream, bytes(range(10)), None))
    events = receiver.receive_datagram(data, 0.0)
    assert [f.codes for f in frames_received(events)] == [tuple(range(10))] * 2
    header = DatagramHeader(kind=KIND_FAP, auth=False, key=False, count=1, seq=5)  # a gap
    data = join_datagram(RawDatagram(header, None, bytes(range(10)), None))
    # at 10 fps and 2 frames a datagram, seq 5 is sent 1 s after seq 0 (it can't come sooner)
    events = receiver.receive_datagram(data, 1.0) + receiver.poll(1.1)
    assert lost_count(events) == 8  # seq 1..4 missing, 2 frames each like the last key
    assert [f.exact for f in frames_received(events)] == [True]  # FAP frames stand alone
    events = ReceiverSession().receive_datagram(data, 0.0)
    assert isinstance(events[0], DatagramMalformed) and "no decoder" in events[0].reason


def test_sender_refuses_bad_input() -> None:
    sender = SenderSession()
    with pytest.raises(ProtocolError, match="codes range"):
        sender.push(np.array([300] * 10), True, 0.0)
    with pytest.raises(ProtocolError, match="shape"):
        sender.push(np.zeros(9, dtype=np.uint8), True, 0.0)
    with pytest.raises(ProtocolError, match="frames_per_datagram is 9"):
        SenderSessionConfig(frames_per_datagram=9)
    with pytest.raises(ProtocolError, match="fps is 0"):
        SenderSessionConfig(fps=0)
    assert sender.push_parameters(None, False, 0.0)  # untracked: values not needed


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    per_datagram=st.integers(1, 4),
    key_interval=st.integers(1, 40),
    loss=st.floats(0, 0.3),
    dup=st.floats(0, 0.3),
    reorder=st.floats(0, 0.3),
)
def test_random_faults_never_show_a_wrong_frame(
    seed: int, per_datagram: int, key_interval: int, loss: float, dup: float, reorder: float
) -> None:
    pair = SessionPair(
        SenderSessionConfig(
            frames_per_datagram=per_datagram, key_interval=key_interval, stream_id=seed % 256
        )
    )
    faults = Faults(
        loss_rate=loss, duplicate_rate=dup, reorder_rate=reorder, seed=seed, reorder_delay=0.07
    )
    pair.run(walk(200, seed=seed, untracked_rate=0.1, step=6), faults)
    got = check_truthful(pair)
    counters = pair.receiver.counters
    assert counters.frames_decoded == len(got)
    assert counters.approximate == sum(not f.exact for f in got)
    if got:  # every frame between the first and the last decoded one is decoded or lost
        lost_between = sum(
            e.count for e in pair.events if isinstance(e, FramesLost) and e.first_clock is not None
        )
        assert got[-1].clock - got[0].clock + 1 == len(got) + lost_between
