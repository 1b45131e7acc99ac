"""``inkface bench room``'s child processes: the room's players, the simulated
publishers and their counting subscriber.

- ``play URL ROOM FOLDER N``: N participants ``p0..p{N-1}`` in one process, each the
  recording ``FOLDER/p{i}.ifp`` played in real time through its own
  ``sender.room.RoomPublisher`` (its own NATS connection, as ``inkface play --room``
  does, without N Python interpreters). All connect (and announce themselves) first and
  print ``{"ready": true}``; a line on stdin starts every stream at once; at the end one
  JSON line: datagrams sent per participant.
- ``pub URL M SECONDS``: M participants on other rooms, 30 datagram-sized messages a
  second each, over M/100 connections; ``sub URL M SECONDS`` counts them. One JSON line
  (sent, or received) at the end.
"""

from __future__ import annotations

import asyncio
import json
import resource
import sys
import threading
import time
from pathlib import Path
from typing import Any

RATE = 30.0
PER_CONNECTION = 100


async def publish(url: str, count: int, seconds: float) -> dict[str, int]:
    import nats

    conns = [await nats.connect(url) for _ in range(max(1, -(-count // PER_CONNECTION)))]
    subjects = [f"inkface.room.sim{i // 50}.p{i}" for i in range(count)]
    payload = bytes(12)
    sent, start, tick = 0, time.monotonic(), 0
    while time.monotonic() - start < seconds:
        for i, subject in enumerate(subjects):
            await conns[i // PER_CONNECTION].publish(subject, payload)
        sent += len(subjects)
        tick += 1
        delay = start + tick / RATE - time.monotonic()
        await asyncio.sleep(max(0.0, delay))
    for nc in conns:
        await nc.flush()
        await nc.close()
    return {"sent": sent}


async def subscribe(url: str, count: int, seconds: float) -> dict[str, int]:
    import nats

    nc = await nats.connect(url, pending_size=64 * 2**20)
    received = 0

    async def tally(msg: object) -> None:
        nonlocal received
        received += 1

    for room in range(-(-count // 50)):
        await nc.subscribe(f"inkface.room.sim{room}.*", cb=tally, pending_msgs_limit=2_000_000)
    await nc.flush()
    print(json.dumps({"ready": True}), flush=True)
    await asyncio.sleep(seconds)
    await nc.close()
    return {"received": received}


def play(url: str, room: str, folder: Path, count: int) -> dict[str, Any]:
    from inkface.commands.play import play_udp
    from inkface.protocol import read_any_recording
    from inkface.sender.room import RoomPublisher

    recordings = [read_any_recording(folder / f"p{i}.ifp") for i in range(count)]
    publishers = [
        RoomPublisher([url], room, f"p{i}", fps=rec.fps, queue_limit=256).start()
        for i, rec in enumerate(recordings)
    ]
    print(json.dumps({"ready": True}), flush=True)
    sys.stdin.readline()
    sent = [0] * count

    def one(index: int) -> None:
        recording, publisher = recordings[index], publishers[index]
        sent[index] = play_udp(recording, ("127.0.0.1", 0), transport=publisher)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return {"sent": sent, "cpu_s": usage.ru_utime + usage.ru_stime}


def main(argv: list[str]) -> int:
    if argv[0] == "play":
        result: dict[str, Any] = play(argv[1], argv[2], Path(argv[3]), int(argv[4]))
    elif argv[0] == "pub":
        result = asyncio.run(publish(argv[1], int(argv[2]), float(argv[3])))
    else:
        result = asyncio.run(subscribe(argv[1], int(argv[2]), float(argv[3])))
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
