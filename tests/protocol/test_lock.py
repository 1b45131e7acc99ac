"""The source lock (docs/protocol.md 4.5) with made-up times: who drives the face."""

from __future__ import annotations

from inkface.protocol import LockConfig, SourceLock

REAL, STRANGER = ("10.0.0.1", 5000), ("10.0.0.9", 6000)
FPS = 30.0


def _stream(lock: SourceLock, source: object, start: float, seconds: float) -> list[bool]:
    """A sender at 30 datagrams/s of one frame: the lock's answer to each datagram."""
    return [
        lock.valid(source, 1, FPS, start + i / FPS)
        for i in range(int(seconds * FPS))
        if lock.screen(source, start + i / FPS)
    ]


def test_the_first_sender_locks_and_others_are_screened_out_while_it_sends() -> None:
    lock = SourceLock()
    assert _stream(lock, REAL, 0.0, 2.0)[0]
    assert lock.locked == REAL
    assert not lock.screen(STRANGER, 1.0)  # foreign, never parsed
    assert lock.changes == 0


def test_one_datagram_during_a_long_pause_does_not_take_the_face() -> None:
    # was (receiver.daemon, relock_s): any datagram of another sender after 3 s of
    # silence took over, and the real sender was foreign when it came back
    lock = SourceLock()
    _stream(lock, REAL, 0.0, 10.0)
    assert lock.screen(STRANGER, 14.0)  # 4 s of silence: worth a look
    assert not lock.valid(STRANGER, 1, FPS, 14.0)
    assert all(_stream(lock, REAL, 15.0, 2.0))
    assert lock.locked == REAL and lock.changes == 0


def test_after_a_sustained_silence_a_sender_with_a_history_takes_over() -> None:
    lock = SourceLock()
    _stream(lock, REAL, 0.0, 10.0)
    answers = _stream(lock, STRANGER, 10.0, 5.0)  # the real sender is gone
    assert lock.locked == STRANGER and lock.changes == 1
    first = answers.index(True)
    # not before relock_s of silence, and at most a history's confirmation after it
    assert 3.0 * FPS - 1 <= first + 2.25 * FPS <= 3.0 * FPS + 0.5 * FPS + 2


def test_a_stranger_that_locked_first_with_a_burst_loses_to_a_sender_that_keeps_going() -> None:
    # was: a stranger that sent first held the face for relock_s after its last
    # datagram, and the real sender's datagrams were all foreign meanwhile
    lock = SourceLock()
    for i in range(3):
        lock.valid(STRANGER, 1, FPS, i * 0.001)
    answers = _stream(lock, REAL, 0.01, 2.0)
    assert lock.locked == REAL and lock.changes == 1
    assert answers.index(True) <= 0.6 * FPS  # grace_s after the burst, confirm_s of history


def test_the_sender_with_the_longer_history_keeps_the_face() -> None:
    lock = SourceLock()
    _stream(lock, REAL, 0.0, 1.0)
    for i in range(60):  # a second sender while the first goes on
        t = 1.0 + i / FPS
        assert not lock.screen(STRANGER, t) or not lock.valid(STRANGER, 1, FPS, t)
        lock.valid(REAL, 1, FPS, t)
    assert lock.locked == REAL and lock.changes == 0


def test_a_flood_of_valid_datagrams_never_builds_a_history() -> None:
    # was: a flood of valid-looking datagrams from another port once took the lock
    lock = SourceLock(LockConfig(relock_s=3.0))
    _stream(lock, REAL, 0.0, 5.0)
    took = [lock.valid(STRANGER, 1, FPS, 8.5 + i * 1e-4) for i in range(20_000)]  # 10k/s
    assert not any(took) and lock.locked == REAL


def test_a_flood_that_locked_first_loses_the_face_to_a_real_sender() -> None:
    # a flood of valid datagrams that came before the real sender locked first; it sends
    # faster than any sender, so its datagrams don't count as heard and it falls silent
    lock = SourceLock()
    took_at = None
    for i in range(30_000):  # 3 s of a 10 k/s flood, a real sender from 0.1 s on
        t = i * 1e-4
        lock.valid(STRANGER, 1, FPS, t)
        if i % 333 == 0 and t >= 0.1 and lock.screen(REAL, t) and lock.valid(REAL, 1, FPS, t):
            took_at = t if took_at is None else took_at
        if i == 20:
            assert lock.locked == STRANGER
    assert lock.locked == REAL and lock.changes == 1
    assert took_at is not None and took_at <= 1.2
