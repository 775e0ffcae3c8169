"""The coordinator service (see services/__init__.py)."""
