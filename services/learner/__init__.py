"""The learner service (see services/__init__.py)."""
