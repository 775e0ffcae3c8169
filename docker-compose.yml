# `docker compose run --rm demo` runs the same demo as `make demo`, in the image of infra/Dockerfile.
# Real ScenarioNet files are mounted read-only from ../shared/data/scenarionet (override with
# SCENARIONET_DIR); results land in ./runs on the host.
name: alignadv

x-alignadv: &alignadv
  build:
    context: .
    dockerfile: infra/Dockerfile
  image: alignadv:latest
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
