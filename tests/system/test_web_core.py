"""inkface.web_core without sockets: frame packing, bounded queues, reports, pacing, token."""

from __future__ import annotations

import pytest

from inkface.web_core import (
    FRAME,
    Hub,
    RecordingPacer,
    StatsBoard,
    ViewerQueue,
    WebError,
    WebFrame,
    pack_frame,
    token_matches,
    unpack_frame,
)

CODES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 255)


def test_a_frame_is_23_bytes_and_round_trips() -> None:
    frame = WebFrame(CODES, True, 7, 12.3456, 98765.0, restart=True)
    data = pack_frame(frame)
    assert len(data) == FRAME.size == 23
    assert unpack_frame(data) == frame


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"\x40" * 22, "frame is 22 bytes, a frame is 23"),
        (b"\x80" + bytes(22), "frame flags 0x80: version 2, expected 1"),
    ],
)
def test_a_bad_frame_is_refused_with_its_reason(data: bytes, message: str) -> None:
    with pytest.raises(WebError, match=message):
        unpack_frame(data)


def test_a_full_queue_drops_its_oldest_frames() -> None:
    queue = ViewerQueue(limit=3)
    for value in range(5):
        queue.put(bytes([value]))
    assert queue.dropped == 2
    assert [queue.pop(), queue.pop(), queue.pop(), queue.pop()] == [b"\x02", b"\x03", b"\x04", None]


def test_a_slow_viewer_drops_frames_and_the_others_get_every_one() -> None:
    hub = Hub(queue_frames=4)
    (fast, fast_queue), (_, slow_queue) = hub.join(), hub.join()
    for seq in range(10):
        hub.publish(CODES, True, seq / 30, 0.0)
        assert unpack_frame(fast_queue.pop()).seq == seq  # type: ignore[arg-type]
    assert fast_queue.dropped == 0 and slow_queue.dropped == 6
    assert [unpack_frame(slow_queue.pop()).seq for _ in range(4)] == [6, 7, 8, 9]  # type: ignore[arg-type]
    hub.leave(fast)
    assert list(hub.viewers) == [2]


def test_reports_are_checked_and_aggregated() -> None:
    hub, board = Hub(), StatsBoard(keep_s=10)
    viewer, _ = hub.join()
    board.report(viewer, {"frames_received": 5, "frames_drawn": 4, "fps": 30.0})
    with pytest.raises(WebError, match="report fps is 'x', expected a number"):
        board.report(viewer, {"fps": "x"})
    snapshot = board.snapshot(hub, 0.0)
    assert snapshot["viewers"][0]["frames_drawn"] == 4 and snapshot["viewers"][0]["connected"]
    hub.leave(viewer)
    board.left(viewer, 1.0)
    assert board.snapshot(hub, 5.0)["viewers"][0]["connected"] is False
    assert board.snapshot(hub, 20.0)["viewers"] == []


def test_the_pacer_gives_due_frames_in_order_and_loops() -> None:
    pacer = RecordingPacer([0.0, 0.1, 0.2], start=100.0, interval=0.1, loop=True)
    assert pacer.due(100.05) == [(0, 0.0)]
    assert pacer.due(100.25) == [(1, 0.1), (2, 0.2)]
    assert pacer.due(100.35) == [(0, pytest.approx(0.3))]
    once = RecordingPacer([0.0], start=0.0, interval=0.1)
    assert once.due(1.0) == [(0, 0.0)] and once.next_deadline() is None


def test_the_token_must_match_exactly() -> None:
    assert token_matches("abcdefgh", "abcdefgh")
    assert not token_matches(None, "abcdefgh") and not token_matches("abcdefg", "abcdefgh")
