"""Where a render looks: a fixed square view of the whole scene, or a window that follows the SDC.

`compute_view` fits one square view around points that must be shown (capped, so huge maps stay
readable); `follow_views` gives one window per frame, `size_m` metres on a side, centred a little
ahead of the SDC (`LOOK_AHEAD`) so the road it drives into is in view. A 250 m road in a 540 px
"full" GIF draws a car 3-5 px long; the default 80 m follow window draws it ~30 px long. Pure
geometry: no matplotlib, nothing drawn here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import ScenarioValidationError

Bounds = tuple[float, float, float, float]
"""(xmin, xmax, ymin, ymax), metres, scenario frame."""

VIEW_MODES = ("follow", "full")
"""`follow`: a window of `size_m` metres that moves with the SDC; `full`: one view of the whole path."""

DEFAULT_FOLLOW_M = 80.0
"""Side of the follow window, metres (a 4.5 m car is ~30 px in a 540 px frame)."""

MIN_FOLLOW_M, MAX_FOLLOW_M = 10.0, 1000.0
"""Accepted window sides, metres."""

LOOK_AHEAD = 0.25
"""The window centre sits this fraction of the side ahead of the SDC, along its heading."""

MARGIN_M = 12.0
"""Metres of space around everything a full view must show."""

MIN_HALF_EXTENT_M = 30.0
"""Half side of a full view, metres: at least 60 m are shown."""


@dataclass(frozen=True)
class View:
    """A square window onto the scenario frame: centre (x, y) and half side, metres."""

    cx: float
    cy: float
    half: float

    @property
    def bounds(self) -> Bounds:
        return (self.cx - self.half, self.cx + self.half, self.cy - self.half, self.cy + self.half)


def compute_view(must: NDArray[Any], cover: NDArray[Any], max_half: float = 90.0) -> View:
    """Square view of `must` and `cover` with `MARGIN_M` around them, half side capped at `max_half`.

    must:  float[A, 2], metres, points that stay in view when the cap crops (the SDC and the
           candidate at the frame shown), A >= 1.
    cover: float[P, 2], metres, points to show if they fit (their future paths, the route ahead).
    When cropped, the view is the one closest to centring everything that keeps `must` inside.
    """
    must = np.reshape(must, (-1, 2)).astype(np.float64)
    pts = np.vstack([must, np.reshape(cover, (-1, 2))]).astype(np.float64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = float(np.clip((hi - lo).max() / 2.0 + MARGIN_M, MIN_HALF_EXTENT_M, max_half))
    slack = half - MARGIN_M
    m_lo, m_hi = must.min(axis=0), must.max(axis=0)
    low, high = m_hi - slack, m_lo + slack  # centres that keep every `must` point inside
    centre = np.where(low <= high, np.clip((lo + hi) / 2.0, low, high), (m_lo + m_hi) / 2.0)
    return View(float(centre[0]), float(centre[1]), half)


def check_view(mode: str, size_m: float) -> None:
    """ScenarioValidationError unless `mode` is a known view and `size_m` a sensible window side."""
    if mode not in VIEW_MODES:
        raise ScenarioValidationError("view", f"unknown view {mode!r} (views: {', '.join(VIEW_MODES)})")
    if not (np.isfinite(size_m) and MIN_FOLLOW_M <= size_m <= MAX_FOLLOW_M):
        raise ScenarioValidationError("size", f"window side {size_m} m outside [{MIN_FOLLOW_M}, {MAX_FOLLOW_M}] m")


def follow_views(
    position: NDArray[Any], heading: NDArray[Any], valid: NDArray[np.bool_], size_m: float = DEFAULT_FOLLOW_M
) -> list[View]:
    """One window per frame, `size_m` on a side, centred `LOOK_AHEAD`·size ahead of the SDC.

    position: float[T, 2], metres; heading: float[T], radians; valid: bool[T] (at least one True).
    Frames where the SDC is not valid take the window of the nearest valid frame.
    """
    valid = np.asarray(valid, dtype=bool)
    if not valid.any():
        raise ScenarioValidationError("view", "the SDC is never valid: nothing to follow")
    ahead = LOOK_AHEAD * size_m
    pos, yaw = np.asarray(position, np.float64), np.asarray(heading, np.float64)
    centre = pos + ahead * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)  # [T, 2]
    good = np.flatnonzero(valid)
    nearest = good[np.clip(np.searchsorted(good, np.arange(len(valid))), 0, len(good) - 1)]
    before = good[np.clip(np.searchsorted(good, np.arange(len(valid))) - 1, 0, len(good) - 1)]
    frames = np.arange(len(valid))
    pick = np.where(np.abs(before - frames) <= np.abs(nearest - frames), before, nearest)
    centre = centre[pick]
    return [View(float(x), float(y), size_m / 2.0) for x, y in centre]


def union_bounds(views: list[View]) -> Bounds:
    """The smallest bounds holding every view (what a moving window's map must cover)."""
    b = np.array([v.bounds for v in views])
    return (float(b[:, 0].min()), float(b[:, 1].max()), float(b[:, 2].min()), float(b[:, 3].max()))
