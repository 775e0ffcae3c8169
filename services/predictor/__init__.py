"""The predictor service (see services/__init__.py)."""
