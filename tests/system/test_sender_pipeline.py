"""The sender's sans-IO pieces: pipeline (decimate -> encode), rate control, auth tags."""

from __future__ import annotations

import numpy as np
from syshelpers import truth_recording

from inkface.bench.linkemu import LinkConfig, LinkModel
from inkface.protocol import FrameReceived, ReceiverSession, ReplayGuard, Signer, dequantise
from inkface.sender.daemon import SenderPipeline
from inkface.sender.wire import make_encoder


def _decode(datagrams: list[bytes], verifier: object = None) -> list[FrameReceived]:
    session = ReceiverSession(verifier=verifier)  # type: ignore[arg-type]
    out: list[FrameReceived] = []
    for data in datagrams:
        out += [e for e in session.receive_datagram(data, 0.0) if isinstance(e, FrameReceived)]
    return out


def test_pipeline_decimates_and_the_receiver_gets_what_was_recorded() -> None:
    recording = truth_recording(seconds=2.0)
    pipeline = SenderPipeline(30.0, fps=10)
    datagrams: list[bytes] = []
    for i, (values, tracked) in enumerate(
        zip(recording.parameters(), recording.tracked, strict=True)
    ):
        datagrams += pipeline.feed(values, bool(tracked), i / 30)
    datagrams += pipeline.flush(2.0)
    assert pipeline.fps == 10 and len(pipeline.codes) == 20
    frames = _decode(datagrams)
    assert [f.codes for f in frames] == [tuple(int(c) for c in codes) for codes in pipeline.codes]
    # each frame is the mean of its three source frames
    expected = recording.parameters()[:60].reshape(20, 3, 10).mean(axis=1)
    step = dequantise(np.full(10, 1)) - dequantise(np.zeros(10))
    assert np.all(np.abs(dequantise(np.array(pipeline.codes)) - expected) <= step + 1e-9)


def test_untracked_frames_are_sent_as_held() -> None:
    pipeline = SenderPipeline(30.0, fps=30)
    params = truth_recording(seconds=0.5).parameters()
    datagrams: list[bytes] = []
    for i, values in enumerate(params):
        tracked = not 5 <= i < 10
        datagrams += pipeline.feed(values if tracked else None, tracked, i / 30)
    frames = _decode(datagrams)
    assert [f.tracked for f in frames] == [not 5 <= i < 10 for i in range(15)]
    assert frames[7].codes == frames[4].codes


def _link_delays(link_baud: float | None, baud: float = 2400.0) -> tuple[np.ndarray, float]:
    recording = truth_recording(seconds=9.0)
    encoder = make_encoder(30.0, "ours", None, link_baud=link_baud)
    line = LinkModel(LinkConfig(baud=baud))
    delays, errors = [], []
    for i, values in enumerate(recording.parameters()):
        now = i / 30
        codes, datagrams = encoder.encode(values, True, now)
        errors.append(float(np.abs(dequantise(codes) - values).max()))
        for data in datagrams:
            line.offer(data, now)
            delays.append(line.queue_s(now))  # when this frame is off the line, from now
    return np.array(delays), max(errors)


def test_rate_control_keeps_a_slow_line_from_queueing() -> None:
    free, exact_error = _link_delays(None, baud=1800)
    held, coarse_error = _link_delays(1800, baud=1800)
    # the sample's blinks and mouth moves are large changes a deadband of <= 8 codes can't
    # hide, and keys cost what they cost: fewer late frames, not none
    assert np.percentile(held, 95) < 0.1 < np.percentile(free, 95)
    assert (held > 0.08).sum() < (free > 0.08).sum()
    step = float((dequantise(np.full(10, 1)) - dequantise(np.zeros(10))).max())
    assert exact_error <= step
    # a deadband of at most 8 codes, then slew limits: a blink arrives over a few frames
    assert coarse_error <= 0.1


def test_rate_control_slew_limits_a_large_change_and_catches_up() -> None:
    """800 baud, 10 fps: a jump of 80..100 codes in four parameters once the startup keys
    are off the line. The codes move monotonically towards the target (never past it), every
    frame leaves the line within 100 ms of capture once the keys are out, and the codes
    are exact again a few frames after the jump."""
    a = np.full(10, 100, np.uint8)
    b = a.copy()
    b[[3, 4, 7, 9]] = (20, 20, 200, 180)
    encoder = make_encoder(10.0, "ours", None, link_baud=800.0)
    line = LinkModel(LinkConfig(baud=800.0))
    sent, delays = [], []
    for i in range(30):
        now = i / 10
        codes, datagrams = encoder.encode(dequantise(a if i < 15 else b), True, now)
        sent.append(codes.astype(int))
        for data in datagrams:
            line.offer(data, now)
            delays.append(line.queue_s(now))
    assert all(np.array_equal(row, a) for row in sent[:15])  # keys exact, then no change
    after = np.array(sent[15:])
    steps = np.diff(np.vstack([sent[14], after]), axis=0) * np.sign(b.astype(int) - a)
    assert np.all(steps >= 0)  # towards the target only
    assert np.all(np.abs(after - b.astype(int)) <= np.abs(b.astype(int) - a.astype(int)))
    exact = [i for i, row in enumerate(after) if np.array_equal(row, b)]
    assert exact and exact[0] <= 12 and all(np.array_equal(r, b) for r in after[exact[0] :])
    assert max(delays[6:]) <= 0.1


def test_rate_control_leaves_a_roomy_line_exact() -> None:
    _, error = _link_delays(100_000, baud=100_000)
    step = float((dequantise(np.full(10, 1)) - dequantise(np.zeros(10))).max())
    assert error <= step


def test_auth_tags_verify_only_with_the_key_and_only_once() -> None:
    key = b"k" * 32
    now = [1000.0]
    recording = truth_recording(seconds=1.0)
    encoder = make_encoder(30.0, "ours", key, clock=lambda: now[0])
    datagrams: list[bytes] = []
    for values in recording.parameters():
        datagrams += encoder.encode(values, True, now[0])[1]
        now[0] += 1 / 30
    guard = ReplayGuard(key, clock=lambda: now[0])
    assert len(_decode(datagrams, guard)) == 30
    assert _decode(datagrams, guard) == []  # replayed: refused
    assert guard.replays == len(datagrams)
    fresh = ReplayGuard(key, clock=lambda: now[0] + 30.0)  # 30 s later: windows have passed
    assert _decode(datagrams, fresh) == [] and fresh.failures == len(datagrams)
    wrong = ReplayGuard(b"x" * 32, clock=lambda: now[0])
    assert _decode(datagrams, wrong) == []
    signer = Signer(key, clock=lambda: 0.0)
    assert len(signer(b"abc")) == 4 and signer(b"abc") != signer(b"abd")


def test_a_slow_line_gets_its_second_startup_key_once_the_first_is_off_it() -> None:
    """800 baud: the first key (21 bytes) holds the line 210 ms; the second startup key
    comes at the first frame after that, not right behind the first."""
    encoder = make_encoder(10.0, "ours", None, link_baud=800.0)
    codes = dequantise(np.full(10, 100, np.uint8))
    keys = []
    for i in range(8):
        (data,) = encoder.encode(codes, True, i / 10)[1]
        keys.append(len(data) == 21)
    assert keys == [True, False, False, True, False, False, False, False]
    roomy = make_encoder(10.0, "ours", None)  # no rate control: two keys back to back
    assert [len(roomy.encode(codes, True, i / 10)[1][0]) == 21 for i in range(3)] == [
        True,
        True,
        False,
    ]
