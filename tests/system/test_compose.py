"""docker-compose.yml: its structure, and that the commands it runs are real inkface commands.

Docker does not run on the test machines; this checks what can be checked without it:
the file parses as YAML, has a sender and a receiver on one network, the receiver writes
to a volume, and each service's command parses with inkface's own argument parser.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from inkface import cli

yaml = pytest.importorskip("yaml")

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def compose() -> dict[str, object]:
    return yaml.safe_load((REPO / "docker-compose.yml").read_text())  # type: ignore[no-any-return]


def _parse(command: list[str]) -> object:
    assert command[0] == "inkface"
    words = command[1:]
    return cli._build_parser(words).parse_args(words)


def test_two_services_on_one_network(compose: dict[str, object]) -> None:
    services = compose["services"]
    assert isinstance(services, dict) and {"sender", "receiver"} <= set(services)
    networks = [set(s["networks"]) for s in services.values()]
    assert networks[0] == networks[1] and networks[0] <= set(compose["networks"])
    assert services["sender"]["depends_on"] == ["receiver"]
    for service in services.values():
        assert service.get("build", ".") == "." or "image" in service
    assert (REPO / "Dockerfile").is_file()


def test_receiver_writes_a_video_to_a_volume(compose: dict[str, object]) -> None:
    receiver = compose["services"]["receiver"]  # type: ignore[index]
    mounts = {m.split(":")[1] for m in receiver["volumes"]}
    args = _parse(receiver["command"])
    assert args.command == "receive"
    assert args.sink.endswith(".mp4") and str(Path(args.sink).parent) in mounts
    assert args.listen == ("0.0.0.0", 5005)
    assert args.artset in __import__("inkface.receiver.artset", fromlist=["x"]).installed_artsets()


def test_sender_sends_to_the_receiver_by_name(compose: dict[str, object]) -> None:
    sender = compose["services"]["sender"]  # type: ignore[index]
    receiver = compose["services"]["receiver"]  # type: ignore[index]
    args = _parse(sender["command"])
    assert args.command == "send" and args.source == "sample"
    port = _parse(receiver["command"]).listen[1]
    assert args.to == ("receiver", port)
