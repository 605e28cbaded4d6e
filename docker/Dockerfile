# The ground station service and its dashboard. Build from the repository root:
#   docker build -f docker/Dockerfile -t groundstation .
#   docker run --rm -p 127.0.0.1:8080:8080 groundstation        # then open http://127.0.0.1:8080
#
# The service looks for the dashboard in web/ and for the shipped missions in missions/ beside its package
# directory, as in a checkout (groundstation/web_assets.py, groundstation/io/profiles.py); the wheel carries
# neither. So the final stage is laid out like a checkout in /app (groundstation/, web/, missions/) and the
# package is installed from there in editable mode. tests/test_docker.py checks this file against the code.

# Stage 1: the dashboard. It is plain ES modules with no build step; what `make web` does (npm ci in web/, for
# Leaflet) is its whole build, so web/ with its node_modules/ is the output.
FROM node:20-bookworm-slim AS web
WORKDIR /src/web
COPY web/package.json web/package-lock.json ./
RUN npm ci --no-audit --no-fund
# the sources after the install (.dockerignore keeps a host web/node_modules out of the context)
COPY web/ ./

# Stage 2: the service.
FROM python:3.11-slim-bookworm

# ffmpeg: the camera stream (RTSP / UDP) readers
RUN apt-get update \
 && apt-get install -y --no-install-recommends ffmpeg \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml README.md LICENSE ./
COPY groundstation ./groundstation
RUN pip install --no-cache-dir -e /app \
 && python -m compileall -q /app/groundstation \
 && useradd --create-home --uid 1000 operator \
 && mkdir -p /data && chown operator /data

COPY missions ./missions
COPY --from=web /src/web ./web
# The default configuration; docker/compose.yaml mounts the same file over it (edit it there, or mount yours).
COPY docker/groundstation.toml /config/groundstation.toml

# Fail the build, not the first request, when the dashboard or the missions are not where the service looks.
COPY docker/selfcheck.py ./docker/selfcheck.py
RUN python docker/selfcheck.py

USER operator
ENV GROUNDSTATION_DATA_DIR=/data PYTHONUNBUFFERED=1
VOLUME /data
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s \
  CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8080/api/health', timeout=4)"]
# Inside the container the service listens on all interfaces; publish the port on 127.0.0.1 only
# (see compose.yaml) unless other machines must reach it.
CMD ["groundstation", "serve", "--host", "0.0.0.0", "--port", "8080", "--config", "/config/groundstation.toml"]
