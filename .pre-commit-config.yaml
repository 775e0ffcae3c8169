# Hooks run the project's own pinned tools from .venv (`make setup` first); no hook downloads.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format
        language: system
        types: [python]
      - id: proto-drift
        name: protobuf code up to date
        entry: .venv/bin/python -m pytest -q tests/unit/wire/test_proto_drift.py
        language: system
        files: ^(proto/|alignadv/pb/)
        pass_filenames: false
