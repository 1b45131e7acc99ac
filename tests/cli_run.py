"""``inkface.cli.main`` under a time limit, for the tests that feed commands bad input."""

from __future__ import annotations

import threading

from inkface.cli import main


def main_within(seconds: float, argv: list[str]) -> int:
    """``main(argv)`` in a thread: a command that blocks fails the test instead of hanging
    it; an exception that escapes ``main`` (what would be a traceback) is re-raised here."""
    result: list[int | BaseException] = []

    def target() -> None:
        try:
            result.append(main(argv))
        except BaseException as error:  # noqa: BLE001 - re-raised in the test's thread
            result.append(error)

    worker = threading.Thread(target=target, daemon=True)
    worker.start()
    worker.join(seconds)
    assert not worker.is_alive(), f"inkface {' '.join(argv)} did not finish in {seconds} s"
    if isinstance(result[0], BaseException):
        raise result[0]
    return result[0]
