# syntax=docker/dockerfile:1
# The SIAT landscapes service. Build from the repository root:
#   docker build -f docker/Dockerfile -t siat-landscapes .
# Run: docker compose -f docker/compose.yaml up (README.md, "Operations").

# BASE: a Debian 12 image with CPython 3.11 (spyne 2.14 imports on 3.11 only) and its venv
# module as `python3`: python:3.11-slim (Python in /usr/local/bin), or Debian's own python3 and
# python3-venv on debian:bookworm-slim (/usr/bin; the image test builds on such a base). Both
# stages use the same one, so the virtualenv's link to its interpreter holds in the runtime.
ARG BASE=python:3.11-slim

# --- build: the project and its dependencies into a virtualenv (all of them ship wheels for
# CPython 3.11 on Linux, so no compiler is needed). pip's cache is a build cache mount, kept
# between builds and out of every layer; only /opt/venv goes on to the runtime stage.
FROM ${BASE} AS build
ENV PIP_DISABLE_PIP_VERSION_CHECK=1
RUN python3 -m venv /opt/venv
WORKDIR /src
COPY pyproject.toml README.md ./
COPY engine engine
COPY app app
RUN --mount=type=cache,target=/root/.cache/pip \
    /opt/venv/bin/pip install --no-compile . \
 && /opt/venv/bin/python -m compileall -q /opt/venv/lib

# --- runtime: glvnd's EGL and OpenGL, Mesa's llvmpipe driver for headless OpenGL on the CPU (on
# an NVIDIA GPU the container toolkit adds its own EGL: docker/compose.gpu.yaml), libgomp1 for
# numba's threading layer.
FROM ${BASE}
# Debian's security updates keep moving these within bookworm; pinning exact versions would
# break the build at each one, so they are taken at their current bookworm version.
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libopengl0 libgl1-mesa-dri libgomp1 \
 && rm -rf /var/lib/apt/lists/*
RUN useradd --system --uid 10001 --user-group --create-home --home-dir /home/siat siat \
 && install -d -o siat -g siat /var/cache/siat /var/cache/numba /var/lib/siat
COPY --from=build /opt/venv /opt/venv
COPY docker/entrypoint.sh /usr/local/bin/siat-entrypoint
# SIAT_* are the service's settings (README.md, "Operations"); SIAT_WORKERS is the number of
# uvicorn worker processes of `siat serve`. Each worker builds its own caches and starts its
# own render thread and EGL context in the application's lifespan, after it has been spawned.
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/var/cache/numba \
    NUMBA_CPU_NAME=generic \
    SIAT_HOST=0.0.0.0 \
    SIAT_PORT=8000 \
    SIAT_WORKERS=2 \
    SIAT_CACHE_DIR=/var/cache/siat \
    SIAT_SPEC_DB_URL=sqlite:////var/lib/siat/specs.sqlite3
# the landscapes users POST (a single container's store; compose and Kubernetes use PostgreSQL):
# apart from the caches, on a volume of its own so that they outlive the container
VOLUME /var/lib/siat
USER 10001:10001
WORKDIR /home/siat
# Compile the numba kernels now, into NUMBA_CACHE_DIR, for a generic x86-64 CPU (NUMBA_CPU_NAME):
# numba's cache is keyed by the CPU, so kernels built for the build host's would be recompiled,
# ~25 s per worker, by every container on another CPU (and fail where the image runs as an
# arbitrary read-only uid). Warming a tiny view set into a throw-away cache does it, and the
# first request of a new container then pays neither the compilation nor a missing EGL. The
# service's own warm-up (app.service.warm: every shader program a first view draws with) then
# fills Mesa's shader cache of this user (~/.cache/mesa_shader_cache): a container on a CPU of
# the build host's kind starts without compiling shaders (Mesa keys that cache by the CPU).
RUN SIAT_CACHE_DIR=/tmp/siat-build siat warm --regions MT00 --yaws 0 --sizes 64x48 \
 && python -c "from app.service import warm; warm()" \
 && rm -rf /tmp/siat-build
EXPOSE 8000
# /healthz answers while renders run. Docker and compose only mark a failing container
# unhealthy (restart: acts when the process exits); an orchestrator's liveness probe on
# /healthz, or an autoheal sidecar, restarts it.
HEALTHCHECK --interval=15s --timeout=5s --start-period=60s --retries=3 CMD ["siat-entrypoint", "healthcheck"]
ENTRYPOINT ["siat-entrypoint"]
CMD ["serve"]
