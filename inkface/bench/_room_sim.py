"""``inkface bench room``'s simulated publishers and their counting subscriber (a child
process each): M participants on other rooms, 30 datagram-sized messages a second each.

Run as ``python -m inkface.bench._room_sim pub URL M SECONDS`` or ``sub URL M SECONDS``;
prints one JSON line (sent, or received) at the end. Knows nats-py only.
"""

from __future__ import annotations

import asyncio
import json
import sys
import time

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


def main(argv: list[str]) -> int:
    if argv[0] == "pub":
        result = asyncio.run(publish(argv[1], int(argv[2]), float(argv[3])))
    else:
        result = asyncio.run(subscribe(argv[1], int(argv[2]), float(argv[3])))
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
