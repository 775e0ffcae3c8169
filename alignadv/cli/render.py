"""`alignadv render`: draw a scenario (PNG) or its logged motion (GIF)."""

from __future__ import annotations


def render() -> None:
    """Render a scenario to PNG (and GIF with --gif)."""
    raise NotImplementedError
