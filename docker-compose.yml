# `make docker-demo` (or `docker compose run --rm demo`) runs the same demo as `make demo`, in the
# image of infra/Dockerfile. Real ScenarioNet files are mounted read-only from
# ../shared/data/scenarionet (override with SCENARIONET_DIR); results land in ./runs on the host.
# The container runs as HOST_UID:HOST_GID (default 1000:1000, the image's user) so that it can
# write into ./runs: create ./runs first (else Docker creates it owned by root), and pass your ids,
# e.g. `mkdir -p runs && HOST_UID=$(id -u) HOST_GID=$(id -g) docker compose run --rm demo`.
name: alignadv

x-alignadv: &alignadv
  build:
    context: .
    dockerfile: infra/Dockerfile
  image: alignadv:latest
  user: "${HOST_UID:-1000}:${HOST_GID:-1000}"
  environment:
    ALIGNADV_SCENARIONET_DIR: /data/scenarionet
    ALIGNADV_RUNS_DIR: /app/runs
    CI: ${CI:-false}
  volumes:
    - ${SCENARIONET_DIR:-../shared/data/scenarionet}:/data/scenarionet:ro
    - ./runs:/app/runs

services:
  demo:
    <<: *alignadv
    entrypoint: ["python", "-m", "alignadv.demo"]
    command: []

  cli:
    <<: *alignadv
    profiles: ["tools"]
    command: ["--help"]
