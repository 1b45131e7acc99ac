"""SenderSession.key_due: the sender's own answer to "is the next datagram a key?"."""

from __future__ import annotations

from inkface.protocol import SenderSession, SenderSessionConfig, split_datagram

NEUTRAL = (128, 115, 128, 88, 88, 89, 89, 131, 128, 88)


def test_key_due_predicts_every_datagram_kind() -> None:
    session = SenderSession(SenderSessionConfig(fps=10, key_interval=5, startup_keys=2))
    predicted, actual = [], []
    for i in range(23):
        predicted.append(session.key_due)
        (data,) = session.push(NEUTRAL, tracked=i % 7 != 3, now=i / 10)
        actual.append(split_datagram(data).stream is not None)
    assert predicted == actual
    # two startup keys, then every 5 frames after the last key's first frame
    assert [i for i, key in enumerate(actual) if key] == [0, 1, 6, 11, 16, 21]


def test_key_due_after_restart() -> None:
    session = SenderSession(SenderSessionConfig(fps=30))
    for i in range(3):
        session.push(NEUTRAL, True, i / 30)
    assert not session.key_due
    session.restart()
    assert session.key_due


def test_request_key_makes_the_next_datagram_a_key_and_only_that_one() -> None:
    session = SenderSession(SenderSessionConfig(fps=10, key_interval=30, startup_keys=1))
    kinds = []
    for i in range(6):
        if i == 3:
            session.request_key()
            assert session.key_due
        (data,) = session.push(NEUTRAL, True, i / 10)
        kinds.append(split_datagram(data).stream is not None)
    assert kinds == [True, False, False, True, False, False]
