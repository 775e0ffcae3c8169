"""The evaluator service (see services/__init__.py)."""
