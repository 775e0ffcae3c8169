# AlignADV image: the package, its CLI, every service (services/), configs and recorded results, on CPU. One image
# for all of docker-compose.yml (demo, cli, mlflow, evaluator, generator, predictor, coordinator, learner; redis
# uses the official image). Build from the repository root:  docker build -f infra/Dockerfile -t alignadv .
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
COPY services ./services
RUN pip install ".[dev]"

COPY configs ./configs
COPY results ./results
COPY benchmarks ./benchmarks
COPY tests ./tests
COPY Makefile ./
COPY infra/healthcheck.py ./infra/

# Non-root at run time. runs/ is where jobs write: owned by the image's user (uid 1000); the caches
# are writable by any uid, so `docker compose` may run the container as the host user
# (HOST_UID/HOST_GID) to write into a bind-mounted ./runs. /var/lib/mlflow is the MLflow server's
# store (a named volume in compose takes this owner when first created).
RUN useradd --create-home --uid 1000 alignadv \
    && mkdir -p /app/runs /var/lib/mlflow /home/alignadv/.cache/numba /home/alignadv/.cache/matplotlib \
    && chown -R alignadv:alignadv /app/runs /var/lib/mlflow /home/alignadv/.cache
USER alignadv

ENV ALIGNADV_SCENARIONET_DIR=/data/scenarionet \
    ALIGNADV_RUNS_DIR=/app/runs \
    NUMBA_CACHE_DIR=/home/alignadv/.cache/numba \
    MPLCONFIGDIR=/home/alignadv/.cache/matplotlib

# Compile the numba kernels (expert, route localisation, vehicle) once, into the image's cache,
# then open the caches to whichever uid the container runs as.
RUN python -m alignadv.expert.evaluate && chmod -R a+rwX /home/alignadv/.cache

# MLflow tracking server, generator, predictor (the others have no port; they beat a heartbeat in Redis).
EXPOSE 5000 8001 8002

ENTRYPOINT ["alignadv"]
CMD ["--help"]
