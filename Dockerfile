# inkface in a container (used by docker-compose.yml): Python, Mesa's EGL for offscreen GL.
FROM python:3.11-slim
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libegl1 libgl1 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY . /app
RUN pip install --no-cache-dir ".[sender,receiver,rooms]"
ENV XDG_CACHE_HOME=/tmp/cache
