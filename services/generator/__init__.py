"""The generator service (see services/__init__.py)."""
