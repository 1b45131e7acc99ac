# inkface on two machines: a sender and a receiver container on one network.
#
#   docker compose up --build        # the receiver writes out/cartoon.mp4 and out/stats.json
#
# The sender tracks the built-in sample face video ("sample"; to use your own video,
# mount it and give its path instead) and streams it to the receiver by name; the
# receiver binds its UDP port on its own network, renders with the "ink" art set and
# writes the video into the "out" volume (a folder next to this file), stopping 2 s
# after the stream ends. Nothing else is exposed. See README.md ("Two machines") and docs/architecture.md.
services:
  receiver:
    build: .
    command: ["inkface", "receive", "--listen", "0.0.0.0:5005", "--artset", "ink",
              "--sink", "/out/cartoon.mp4", "--idle-exit", "2", "--duration", "300",
              "--stats-json", "/out/stats.json"]
    volumes:
      - ./out:/out
    networks: [inkface]
  sender:
    build: .
    depends_on: [receiver]
    command: ["inkface", "send", "sample", "--to", "receiver:5005", "--fps", "30"]
    networks: [inkface]
  # A room: a NATS server and two participants (one tracked video, one webcam-less
  # sample), drawn by one receiver into out/room.mp4:
  #   docker compose --profile room up --build
  nats:
    image: nats:2.10
    profiles: [room]
    networks: [inkface]
  room-receiver:
    build: .
    profiles: [room]
    depends_on: [nats]
    command: ["inkface", "receive", "--room", "demo", "--server", "nats://nats:4222",
              "--sink", "/out/room.mp4", "--size", "1280x720", "--duration", "30",
              "--stats-json", "/out/room-stats.json"]
    volumes:
      - ./out:/out
    networks: [inkface]
  alice:
    build: .
    profiles: [room]
    depends_on: [room-receiver]
    command: ["inkface", "send", "sample", "--room", "demo", "--server", "nats://nats:4222",
              "--name", "alice", "--artset", "blue"]
    networks: [inkface]
  bob:
    build: .
    profiles: [room]
    depends_on: [room-receiver]
    command: ["inkface", "send", "sample", "--room", "demo", "--server", "nats://nats:4222",
              "--name", "bob", "--artset", "ink"]
    networks: [inkface]
networks:
  inkface: {}
