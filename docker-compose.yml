# The closed loop as containers: `docker compose up` starts redis, mlflow, the evaluator pool, the generator,
# the predictor, the coordinator and the learner, the services `alignadv up` starts as local processes, with the
# same commands (alignadv/cli/launcher.py SERVICE_COMMANDS; tests/unit/test_infra.py checks them against each
# other), the same environment and health checks; everything but redis runs the one image of infra/Dockerfile.
# Ports on the host, loopback only: generator 8001, predictor 8002, MLflow 5000, Redis 6379. More evaluator
# workers: `docker compose up --scale evaluator=4` (each takes its container hostname as --name).
# Knobs (shell or .env): REDIS_URL and MLFLOW_TRACKING_URI (managed services), ALIGNADV_API_TOKEN, EVALUATORS,
# LEARNER_STEPS, LEARNER_T_MAX, LEARNER_WARMUP, LEARNER_SAMPLER, COORDINATOR_EVERY, COORDINATOR_PREDICTOR, RUN_ID (the learner
# and coordinator write under ./runs/compose/$RUN_ID; a new run needs a new RUN_ID). docs/services.md, "Docker
# compose".
#
# `make docker-demo` (or `docker compose run --rm demo`) runs the same demo as `make demo`, in the
# image of infra/Dockerfile (demo is in the profile "demo", so `up` leaves it out and `run` still starts it).
# Real ScenarioNet files are mounted read-only from ../shared/data/scenarionet (override with SCENARIONET_DIR);
# results land in ./runs on the host.
# The containers that write into ./runs run as HOST_UID:HOST_GID (default 1000:1000, the image's user): create
# ./runs first (else Docker creates it owned by root), and pass your ids,
# e.g. `mkdir -p runs && HOST_UID=$(id -u) HOST_GID=$(id -g) docker compose run --rm demo`.
name: alignadv

x-image: &image
  build:
    context: .
    dockerfile: infra/Dockerfile
  image: alignadv:latest

x-alignadv: &alignadv
  <<: *image
  user: "${HOST_UID:-1000}:${HOST_GID:-1000}"
  environment:
    ALIGNADV_SCENARIONET_DIR: /data/scenarionet
    ALIGNADV_RUNS_DIR: /app/runs
    CI: ${CI:-false}
  volumes:
    - ${SCENARIONET_DIR:-../shared/data/scenarionet}:/data/scenarionet:ro
    - ./runs:/app/runs

# What every closed-loop service reads (services/common/settings.py, alignadv/settings.py, the typer envvars of
# the coordinator and the learner). ALIGNADV_API_TOKEN passes through from the shell; unset there, unset here.
x-service-env: &service-env
  REDIS_URL: ${REDIS_URL:-redis://redis:6379/0}
  ALIGNADV_LIBRARY_PREFIX: ${ALIGNADV_LIBRARY_PREFIX:-alignadv:}
  MLFLOW_TRACKING_URI: ${MLFLOW_TRACKING_URI:-http://mlflow:5000}
  ALIGNADV_GENERATOR_URL: http://generator:8001
  ALIGNADV_PREDICTOR_URL: http://predictor:8002
  ALIGNADV_API_TOKEN:
  ALIGNADV_HOST: 0.0.0.0
  ALIGNADV_RUNS_DIR: /app/runs
  CI: ${CI:-false}

x-service: &service
  <<: *image
  user: "${HOST_UID:-1000}:${HOST_GID:-1000}"
  entrypoint: []
  environment: *service-env
  volumes:
    - ./runs:/app/runs
  restart: unless-stopped

x-health: &health
  interval: 10s
  timeout: 5s
  retries: 5
  start_period: 60s

services:
  demo:
    <<: *alignadv
    profiles: ["demo"]
    entrypoint: ["python", "-m", "alignadv.demo"]
    command: []

  cli:
    <<: *alignadv
    profiles: ["tools"]
    command: ["--help"]

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "always", "--save", ""]
    volumes:
      - redis:/data
    ports:
      - "127.0.0.1:${REDIS_PORT:-6379}:6379"
    healthcheck:
      test: ["CMD-SHELL", "redis-cli ping | grep -q PONG"]
      <<: *health
      start_period: 10s
    restart: unless-stopped

  mlflow:
    <<: *image
    # The image's user (uid 1000 owns /var/lib/mlflow, the named volume's mount point). Artifacts are served by
    # the server (mlflow-artifacts:/), so the learner in another container can upload them; --allowed-hosts
    # admits the compose service name besides localhost (MLflow rejects other Host headers).
    entrypoint: []
    command: ["mlflow", "server", "--backend-store-uri", "sqlite:////var/lib/mlflow/mlflow.db",
              "--artifacts-destination", "/var/lib/mlflow/artifacts", "--serve-artifacts",
              "--host", "0.0.0.0", "--port", "5000", "--workers", "1",
              "--allowed-hosts", "mlflow,mlflow:*,localhost,localhost:*,127.0.0.1,127.0.0.1:*"]
    volumes:
      - mlflow:/var/lib/mlflow
    ports:
      - "127.0.0.1:${MLFLOW_PORT:-5000}:5000"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:5000/health', timeout=4)"]
      <<: *health
    restart: unless-stopped

  evaluator:
    <<: *service
    # One worker per container; the consumer name must be unique among live workers: the container hostname.
    command: ["sh", "-c", "exec python -m services.evaluator --name \"$$HOSTNAME\""]
    deploy:
      replicas: ${EVALUATORS:-2}
    healthcheck:
      test: ["CMD-SHELL", "python infra/healthcheck.py evaluator \"$$HOSTNAME\""]
      <<: *health
    depends_on:
      redis:
        condition: service_healthy

  generator:
    <<: *service
    command: ["python", "-m", "services.generator", "--host", "0.0.0.0", "--port", "8001", "--evaluation", "pool"]
    ports:
      - "127.0.0.1:${GENERATOR_PORT:-8001}:8001"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8001/readyz', timeout=4)"]
      <<: *health
    depends_on:
      redis:
        condition: service_healthy
      evaluator:
        condition: service_healthy

  predictor:
    <<: *service
    command: ["python", "-m", "services.predictor", "--host", "0.0.0.0", "--port", "8002"]
    ports:
      - "127.0.0.1:${PREDICTOR_PORT:-8002}:8002"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8002/readyz', timeout=4)"]
      <<: *health
    depends_on:
      redis:
        condition: service_healthy

  coordinator:
    <<: *service
    command: ["python", "-m", "services.coordinator", "--predictor-url", "http://predictor:8002",
              "--every", "${COORDINATOR_EVERY:-25000}", "--predictor", "${COORDINATOR_PREDICTOR:-history}",
              "--run-dir", "/app/runs/compose/${RUN_ID:-default}/coordinator"]
    healthcheck:
      test: ["CMD", "python", "infra/healthcheck.py", "coordinator", "coordinator-0"]
      <<: *health
    depends_on:
      redis:
        condition: service_healthy
      mlflow:
        condition: service_healthy
      predictor:
        condition: service_healthy

  learner:
    <<: *service
    # Trains --steps env steps (the paper's schedule by default), then exits 0 (not restarted; the others stay up).
    command: ["python", "-m", "services.learner", "--config", "configs/td3_log_replay.yaml",
              "--run-dir", "/app/runs/compose/${RUN_ID:-default}/learner", "--steps", "${LEARNER_STEPS:-100000}",
              "--sampler", "${LEARNER_SAMPLER:-capability}", "--t-max", "${LEARNER_T_MAX:-1000000}",
              "--set", "td3.warmup_steps=${LEARNER_WARMUP:-10000}"]
    restart: "no"
    shm_size: 2gb  # Ray's object store lives in /dev/shm (Docker's default is 64 MB)
    healthcheck:
      test: ["CMD", "python", "infra/healthcheck.py", "learner", "learner-0"]
      <<: *health
      start_period: 180s
    depends_on:
      redis:
        condition: service_healthy
      mlflow:
        condition: service_healthy
      generator:
        condition: service_healthy
      coordinator:
        condition: service_healthy

volumes:
  redis:
  mlflow:
