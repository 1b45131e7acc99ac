"""A SenderSession of FAP frames (payload kind 1): the sequencing, keys and signing of the
parameter frames, with frames that each stand alone."""

from __future__ import annotations

import numpy as np
import pytest

from inkface.protocol import (
    KIND_FAP,
    KIND_PARAMETERS,
    FapBodyDecoder,
    FapFrame,
    FrameReceived,
    ProtocolError,
    ReceiverSession,
    ReplayGuard,
    SenderSession,
    SenderSessionConfig,
    Signer,
    StreamRestarted,
    dequantise,
    fap_frame_from_parameters,
    split_datagram,
)

KEY = b"0123456789abcdef"


def _faces(count: int, seed: int = 3) -> list[tuple[tuple[int, ...], FapFrame | None]]:
    """(codes, frame) per frame: random faces, every fifth without one (frame None)."""
    rng = np.random.default_rng(seed)
    out: list[tuple[tuple[int, ...], FapFrame | None]] = []
    for i in range(count):
        codes = rng.integers(0, 256, 10).astype(np.uint8)
        frame = None if i % 5 == 4 else fap_frame_from_parameters(dequantise(codes))
        out.append((tuple(int(c) for c in codes), frame))
    return out


def _receiver(verifier: ReplayGuard | None = None) -> ReceiverSession:
    return ReceiverSession(body_decoders={KIND_FAP: FapBodyDecoder()}, verifier=verifier)


def test_a_fap_stream_decodes_every_frame_with_keys_on_the_clock() -> None:
    sender = SenderSession(
        SenderSessionConfig(
            fps=30, frames_per_datagram=3, key_interval=6, stream_id=9, kind=KIND_FAP
        )
    )
    receiver = _receiver()
    faces = _faces(20)
    datagrams: list[bytes] = []
    for i, (_, frame) in enumerate(faces):
        datagrams += sender.push_fap(frame, 10.0 + i / 30)
    datagrams += sender.flush()
    events = [e for i, d in enumerate(datagrams) for e in receiver.receive_datagram(d, 10.0 + i)]
    received = [e for e in events if isinstance(e, FrameReceived)]
    shown, last = [], None
    for codes, frame in faces:
        last = codes if frame is not None else last
        shown.append(last)
    assert [e.codes for e in received] == shown
    assert [e.tracked for e in received] == [frame is not None for _, frame in faces]
    assert all(e.exact for e in received)
    headers = [split_datagram(d).header for d in datagrams]
    assert {h.kind for h in headers} == {KIND_FAP}
    assert [h.seq for h in headers] == list(range(7))
    # first clocks 0, 3, 6, ...: the two startup keys, then one at 9 and at 15 (>= 6 after)
    assert [i for i, h in enumerate(headers) if h.key] == [0, 1, 3, 5]
    assert [h.count for h in headers] == [3] * 6 + [2]
    assert sender.counters.frames == 20 and sender.counters.key_datagrams == 4
    assert sender.clock == 20


def test_a_signed_fap_stream_passes_the_replay_guard() -> None:
    sender = SenderSession(
        SenderSessionConfig(stream_id=2, kind=KIND_FAP), authenticator=Signer(KEY, lambda: 50.0)
    )
    receiver = _receiver(verifier=ReplayGuard(KEY, lambda: 50.5))
    events = []
    for i, (_, frame) in enumerate(_faces(8)):
        for data in sender.push_fap(frame, i / 30):
            assert split_datagram(data).auth_tag is not None
            events += receiver.receive_datagram(data, i / 30)
            events += receiver.receive_datagram(data, i / 30)  # a copy: refused
    assert len([e for e in events if isinstance(e, FrameReceived)]) == 8
    assert receiver.counters.unauthenticated == 8


def test_restart_and_request_key_work_as_for_parameter_frames() -> None:
    sender = SenderSession(SenderSessionConfig(stream_id=4, key_interval=100, kind=KIND_FAP))
    receiver = _receiver()
    frame = fap_frame_from_parameters(dequantise(np.full(10, 128, np.uint8)))
    keys = []
    for i in range(6):
        if i == 3:
            sender.request_key()
        if i == 5:
            sender.restart(stream_id=5)
        (data,) = sender.push_fap(frame, i / 30)
        keys.append(split_datagram(data).header.key)
        events = receiver.receive_datagram(data, i / 30)
    assert keys == [True, True, False, True, False, True]
    assert any(isinstance(e, StreamRestarted) for e in events) and sender.stream_id == 5


def test_each_kind_has_its_own_push() -> None:
    fap = SenderSession(SenderSessionConfig(kind=KIND_FAP))
    with pytest.raises(
        ProtocolError,
        match="push adds parameter frames, but this session sends "
        "FAP frames \\(kind 1\\): use push_fap",
    ):
        fap.push(np.zeros(10, np.uint8), True, 0.0)
    with pytest.raises(ProtocolError, match="use push_fap"):
        fap.push_parameters(None, False, 0.0)
    ours = SenderSession(SenderSessionConfig(kind=KIND_PARAMETERS))
    with pytest.raises(
        ProtocolError,
        match="push_fap adds FAP frames, but this session sends "
        "parameter frames \\(kind 0\\): use push",
    ):
        ours.push_fap(None, 0.0)
    with pytest.raises(ProtocolError, match="kind is 2, it must be 0 \\(parameter frames\\) or 1"):
        SenderSessionConfig(kind=2)


def test_a_frame_that_cannot_be_encoded_is_refused_and_not_added() -> None:
    sender = SenderSession(SenderSessionConfig(frames_per_datagram=2, kind=KIND_FAP))
    with pytest.raises(ProtocolError, match="FAP 3 value 5 is not a multiple of its step 8"):
        sender.push_fap(FapFrame(((3, 5),)), 0.0)
    assert sender.clock == 0 and sender.flush() == []
