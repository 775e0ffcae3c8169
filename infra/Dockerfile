# AlignADV image: the package, its CLI, configs and recorded results (and later every service), on CPU.
# Build from the repository root:  docker build -f infra/Dockerfile -t alignadv .
# (.dockerignore keeps virtual environments, runs/, data/ and caches out of the build context.)
FROM python:3.11-slim AS base

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg

WORKDIR /app

# torch first, CPU-only wheel (no CUDA libraries: the image runs on CPU), with the same pin as
# pyproject.toml; the later `pip install` finds it satisfied. Its own layer, so it caches well.
RUN pip install --index-url https://download.pytorch.org/whl/cpu "torch==2.13.0"

COPY pyproject.toml README.md ./
COPY alignadv ./alignadv
COPY proto ./proto
RUN pip install ".[dev]"

COPY configs ./configs
COPY results ./results
COPY benchmarks ./benchmarks
COPY tests ./tests
COPY Makefile ./

# Non-root at run time. runs/ is where jobs write: owned by the image's user (uid 1000); the caches
# are writable by any uid, so `docker compose` may run the container as the host user
# (HOST_UID/HOST_GID) to write into a bind-mounted ./runs.
RUN useradd --create-home --uid 1000 alignadv \
    && mkdir -p /app/runs /home/alignadv/.cache/numba /home/alignadv/.cache/matplotlib \
    && chown -R alignadv:alignadv /app/runs /home/alignadv/.cache
USER alignadv

ENV ALIGNADV_SCENARIONET_DIR=/data/scenarionet \
    ALIGNADV_RUNS_DIR=/app/runs \
    NUMBA_CACHE_DIR=/home/alignadv/.cache/numba \
    MPLCONFIGDIR=/home/alignadv/.cache/matplotlib

# Compile the numba kernels (expert, route localisation, vehicle) once, into the image's cache,
# then open the caches to whichever uid the container runs as.
RUN python -m alignadv.expert.evaluate && chmod -R a+rwX /home/alignadv/.cache

ENTRYPOINT ["alignadv"]
CMD ["--help"]
