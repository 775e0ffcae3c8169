# AlignADV: every target that needs the virtual environment creates it first, so `make demo` and
# `make test` work on a fresh clone with nothing installed by hand.
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
STAMP  := $(VENV)/.alignadv-installed
# pytest workers: both cores of the reference machine; override with `make test XDIST=0`.
XDIST  ?= 2

# `make mlflow-ui`: the MLflow UI on the project's tracking store (what `alignadv train` writes).
MLFLOW_STORE ?= runs/mlruns
MLFLOW_HOST  ?= 127.0.0.1
MLFLOW_PORT  ?= 5000

.PHONY: setup test test-fast lint format bench demo up docker-demo proto clean help mlflow-ui

help:  ## list targets
	@grep -E '^[a-z-]+:.*##' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	# torch first and pinned: the CPU wheel of this machine (a constraint caps the version).
	$(PIP) install --quiet "torch==2.13.0"
	$(PIP) install --quiet -e ".[dev]"
	@touch $(STAMP)

setup: $(STAMP)  ## create .venv and install alignadv with its dev extras

test: $(STAMP)  ## the full test suite (unit, integration, e2e)
	$(PY) -m pytest -n $(XDIST) --timeout=900 -q

test-fast: $(STAMP)  ## unit tests only
	$(PY) -m pytest -n $(XDIST) -q tests/unit

lint: $(STAMP)  ## ruff (lint + format check), mypy on the core, import contracts (lint-imports)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy alignadv services
	$(VENV)/bin/lint-imports

format: $(STAMP)  ## apply ruff's fixes and formatting
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

proto: $(STAMP)  ## regenerate alignadv/pb/alignadv_pb2.py from proto/alignadv.proto
	$(PY) -m alignadv.pb.generate

bench: $(STAMP)  ## benchmarks; JSON results under benchmarks/results/
	$(PY) -m benchmarks.run

demo: $(STAMP)  ## import, summarise, render the real scenarios, perturb 3, then a short closed loop through all services (runs/demo/)
	$(PY) -m alignadv.demo

up: $(STAMP)  ## all services as local processes (Redis, MLflow, evaluators, generator, predictor, coordinator, learner); Ctrl-C stops them
	$(VENV)/bin/alignadv up $(UP_ARGS)

mlflow-ui: $(STAMP)  ## MLflow UI on the runs' tracking store (runs/mlruns) at http://127.0.0.1:5000 (MLFLOW_PORT=...)
	@mkdir -p $(MLFLOW_STORE)/artifacts
	$(VENV)/bin/mlflow ui --backend-store-uri "sqlite:///$(abspath $(MLFLOW_STORE))/mlflow.db" \
		--default-artifact-root "$(abspath $(MLFLOW_STORE))/artifacts" --host $(MLFLOW_HOST) --port $(MLFLOW_PORT)

docker-demo:  ## the demo in the Docker image (docker compose), writing to ./runs as the host user
	mkdir -p runs
	HOST_UID=$$(id -u) HOST_GID=$$(id -g) docker compose run --rm --build demo

clean:  ## remove build outputs (keeps .venv)
	rm -rf runs/ .pytest_cache .mypy_cache .ruff_cache build *.egg-info
