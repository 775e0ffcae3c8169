# AlignADV image: the package, its CLI and (later) every service, on CPU.
# Build from the repository root:  docker build -f infra/Dockerfile -t alignadv .
FROM python:3.11-slim AS base

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg

WORKDIR /app

# torch first, with the same pin as the Makefile, so the dependency layer caches well. From PyPI this
# is the default (CUDA-capable) wheel; everything runs on the CPU as well.
RUN pip install "torch==2.13.0"

COPY pyproject.toml README.md ./
COPY alignadv ./alignadv
COPY proto ./proto
RUN pip install ".[dev]"

COPY benchmarks ./benchmarks
COPY tests ./tests
COPY Makefile ./

# Non-root at run time; runs/ is where jobs write.
RUN useradd --create-home --uid 1000 alignadv && mkdir -p /app/runs && chown -R alignadv /app/runs
USER alignadv

ENV ALIGNADV_SCENARIONET_DIR=/data/scenarionet \
    ALIGNADV_RUNS_DIR=/app/runs \
    NUMBA_CACHE_DIR=/home/alignadv/.cache/numba

# Compile the numba kernels (expert, route localisation) once, into the image's cache.
RUN python -m alignadv.expert.evaluate

ENTRYPOINT ["alignadv"]
CMD ["--help"]
