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
networks:
  inkface: {}
