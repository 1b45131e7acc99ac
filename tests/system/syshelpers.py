"""Helpers for the system tests (importable: this folder is on sys.path under pytest)."""

from __future__ import annotations

import numpy as np

from inkface import sample_video
from inkface.protocol import Recording


def truth_recording(seconds: float = 3.0, fps: float = 30.0) -> Recording:
    """The sample video's own parameters (what it was drawn from) as a recording."""
    params = np.array([sample_video.truth(i / fps) for i in range(int(seconds * fps))])
    return Recording.from_parameters(fps, params, metadata={"source": "sample truth"})


def run_receiver(daemon: object, *, during: object = None) -> dict[str, object]:
    """Run a ReceiverDaemon here (its GL context is this thread's) while ``during()`` runs
    in a thread; returns the daemon's final stats."""
    import threading

    errors: list[BaseException] = []

    def side() -> None:
        try:
            during()  # type: ignore[operator]
        except BaseException as error:  # noqa: BLE001 - re-raised below
            errors.append(error)

    thread = threading.Thread(target=side, daemon=True) if during is not None else None
    if thread is not None:
        thread.start()
    try:
        stats = daemon.run()  # type: ignore[attr-defined]
    finally:
        if thread is not None:
            thread.join(timeout=30)
    if errors:
        raise errors[0]
    return stats  # type: ignore[no-any-return]


def null_daemon(renderer: object, fps: float = 30.0, **kwargs: object) -> object:
    """A UDP ReceiverDaemon on 127.0.0.1 port 0 with ``renderer`` and a null sink."""
    from inkface.receiver.daemon import ReceiverConfig, ReceiverDaemon
    from inkface.receiver.sinks import NullSink

    size = renderer.size  # type: ignore[attr-defined]
    config = ReceiverConfig(
        artset="unused", sink="null", listen=("127.0.0.1", 0), size=size, fps=fps, **kwargs
    )  # type: ignore[arg-type]
    return ReceiverDaemon(config, renderer=renderer, sink=NullSink(size, fps))
