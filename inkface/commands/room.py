"""``inkface room serve``: run the embedded NATS server a room's participants meet on.

``inkface room serve [--listen HOST:PORT] [--websocket HOST:PORT] [--cluster NAME
--routes URL,...]`` starts the real nats-server (the ``rooms`` extra's binary) with a
generated config, prints the URL participants give as ``--server``, and runs until
Ctrl-C / SIGTERM. It binds 127.0.0.1:4222 unless told otherwise (docs/rooms.md).
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

from inkface._signals import stop_on_signals
from inkface.rooms import EmbeddedServer, RoomError, ServerConfig, listen_address, split_routes

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    serve = sub.add_parser(
        "serve",
        help="run an embedded NATS server for rooms and print its URL",
        description="Run an embedded NATS server (nats-server) for rooms; prints its URL.",
    )
    serve.add_argument(
        "--listen",
        type=listen_address,
        default=("127.0.0.1", 4222),
        metavar="HOST:PORT",
        help="client address (default 127.0.0.1:4222; 0.0.0.0:4222 to be reachable from "
        "other machines: then give --user)",
    )
    serve.add_argument(
        "--websocket", type=listen_address, metavar="HOST:PORT", help="also a WebSocket port"
    )
    serve.add_argument("--cluster", metavar="NAME", help="join a cluster of this name")
    serve.add_argument(
        "--cluster-listen",
        type=listen_address,
        metavar="HOST:PORT",
        help="where this node takes routes from the others (default: --listen's host, any port)",
    )
    serve.add_argument(
        "--routes", type=split_routes, default=(), metavar="URL,...", help="the other nodes"
    )
    serve.add_argument("--server-name", metavar="NAME", help="this node's name in the cluster")
    serve.add_argument(
        "--user",
        type=Path,
        metavar="FILE",
        help="require this login: a file with user:password on one line (clients: --creds)",
    )


def _users(path: Path | None) -> tuple[tuple[str, str], ...]:
    if path is None:
        return ()
    from inkface.rooms import nats_options

    options = nats_options(path)
    if "user" not in options:
        raise RoomError(f"--user {path}: expected one line user:password")
    return ((options["user"], options["password"]),)


def run(args: argparse.Namespace) -> int:
    if args.routes and args.cluster is None:
        raise RoomError("--routes needs --cluster NAME")
    config = ServerConfig(
        listen=args.listen,
        websocket=args.websocket,
        cluster=args.cluster,
        cluster_listen=args.cluster_listen,
        routes=args.routes,
        server_name=args.server_name,
        users=_users(args.user),
    )
    stop = threading.Event()
    with EmbeddedServer(config) as server, stop_on_signals(stop.set):
        print(server.url, flush=True)
        if server.route_url is not None:
            print(f"inkface room: routes from other nodes: {server.route_url}", file=sys.stderr)
        if config.websocket is not None:
            host, port = config.websocket
            print(f"inkface room: websocket on ws://{host}:{port}", file=sys.stderr)
        while not stop.wait(0.5):
            if not server.running():
                raise RoomError("nats-server stopped")
    return 0
