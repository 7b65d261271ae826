# CPGM planning service: HTTP (uvicorn) and an embedded zenoh session.
# See docs/deploy.md.
#
#   docker build -t cpgm .
#   docker run --rm --init -p 127.0.0.1:8000:8000 -p 127.0.0.1:7447:7447 cpgm
#
# BASE_IMAGE is any Debian bookworm image with python3 (>= 3.11) and its venv
# module. Both stages use the same one, so the virtual environment's
# interpreter path, and with it every site-packages path the numba cache
# is keyed on, is the same where the venv is built and where it runs.
# scripts/container-test builds with a local Debian root filesystem instead
# (--build-arg BASE_IMAGE=localhost/...).
ARG BASE_IMAGE=python:3.12.12-slim-bookworm@sha256:593bd06efe90efa80dc4eee3948be7c0fde4134606dd40d8dd8dbcade98e669c

FROM ${BASE_IMAGE} AS build

ENV LANG=C.UTF-8 \
    PATH=/opt/cpgm/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1

RUN python3 -m venv /opt/cpgm/venv

# Dependencies first, from the lock alone (the service's part of uv.lock, see
# scripts/lock.py), so that a change to the code does not download them again,
# and every build gets the same files: pip checks each one against its hash.
COPY requirements/service.txt /src/requirements/service.txt
RUN pip install --no-cache-dir --require-hashes --requirement /src/requirements/service.txt

# The locked set has the build backend too, so nothing unpinned is fetched here.
COPY . /src
RUN pip install --no-cache-dir --no-deps --no-build-isolation /src/client /src \
    && pip check


FROM ${BASE_IMAGE} AS runtime

# numba keys its cache on the CPU as well; "generic" code runs, and its cache
# is valid, on any x86-64 machine, so the image is ready in seconds wherever it
# is pulled. Build with --build-arg NUMBA_CPU_NAME=x86-64-v3 (or another LLVM CPU
# name) for a fleet known to have it.
ARG NUMBA_CPU_NAME=generic

LABEL org.opencontainers.image.title="cpgm" \
      org.opencontainers.image.description="Collision probability grid maps and improved A* path planning over HTTP and Eclipse Zenoh"

ENV LANG=C.UTF-8 \
    PATH=/opt/cpgm/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/opt/cpgm/numba-cache \
    NUMBA_CPU_NAME=${NUMBA_CPU_NAME} \
    CPGM_HTTP_HOST=0.0.0.0 \
    CPGM_HTTP_PORT=8000 \
    CPGM_ZENOH_LISTEN='["tcp/0.0.0.0:7447"]'

# The cache directory belongs to the service user: numba only uses a cache
# directory it can write to, and otherwise compiles again at start.
RUN groupadd --gid 10001 cpgm \
    && useradd --no-log-init --uid 10001 --gid 10001 --home-dir /opt/cpgm \
        --no-create-home --shell /usr/sbin/nologin cpgm \
    && install -d -o 10001 -g 10001 -m 0755 /opt/cpgm/numba-cache

COPY --from=build /opt/cpgm/venv /opt/cpgm/venv

USER 10001:10001
WORKDIR /opt/cpgm

# Compile every kernel now, in this stage, as the service user, against the
# files exactly where they will run: a container then loads them from the
# cache instead of compiling for tens of seconds. The build fails when the
# warmup left nothing in the cache.
RUN cpgm warmup \
    && test -n "$(find /opt/cpgm/numba-cache -name '*.nbi' -print -quit)" \
    && touch /opt/cpgm/numba-cache/.warmup-stamp

EXPOSE 8000 7447

HEALTHCHECK --interval=15s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request as u; k = os.environ.get('CPGM_API_KEY'); u.urlopen(u.Request('http://127.0.0.1:%s/readyz' % os.environ.get('CPGM_HTTP_PORT', '8000'), headers={'X-API-Key': k} if k else {}), timeout=4)"]

ENTRYPOINT ["cpgm"]
CMD ["serve"]
