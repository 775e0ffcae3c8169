"""Intelligent Driver Model (Treiber, Hennecke & Helbing 2000), vectorised over agents.

Car following for every synthesised vehicle, cyclist and pedestrian: the acceleration from the
agent's speed, its desired speed and the gap to what is ahead (a leader, or a standing obstacle
such as a red stop line or a conflict zone it must yield at). Above the desired speed it uses the
IIDM free-road term (Treiber & Kesting 2013), which brakes with at most `b` instead of the IDM's
(v/v0)^4 blow-up when a curve lowers the desired speed. Pure functions; no state, no randomness.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

DELTA: float = 4.0
"""IDM acceleration exponent (dimensionless), the standard value."""

B_SLOW_DOWN: float = 2.5
"""m/s^2: braking a driver accepts to come down to a lower desired speed (a curve ahead); the IIDM
free-road term above v0 decelerates with at most max(b, B_SLOW_DOWN), so a gentle driver (small b)
still follows the curve-speed profile (`tables.B_CURVE` = 1.2 m/s^2) instead of overshooting it."""

MIN_GAP_M: float = 0.1
"""Metres: gaps are floored here so that the interaction term stays finite."""

F = NDArray[np.float64]


def free_road(v: F, v0: F, a: F, b: F) -> F:
    """IIDM free-road acceleration (m/s^2) at speed v towards desired speed v0 (m/s), arrays [M]."""
    v0 = np.maximum(v0, 0.1)
    below = a * (1.0 - (v / v0) ** DELTA)
    slow = np.maximum(b, B_SLOW_DOWN)
    above = -slow * (1.0 - (v0 / np.maximum(v, 1e-6)) ** (a * DELTA / slow))
    return np.where(v <= v0, below, above)


def idm_accel(v: F, v0: F, gap: F, dv: F, a: F, b: F, headway: F, s0: F) -> F:
    """IDM acceleration in m/s^2, arrays [M].

    v: own speed (m/s); v0: desired speed (m/s); gap: bumper-to-bumper distance to the leader (m,
    +inf for none); dv = v - v_leader (m/s, approach rate); a: maximum acceleration (m/s^2);
    b: comfortable deceleration (m/s^2); headway: desired time gap T (s); s0: jam distance (m).
    """
    s_star = s0 + np.maximum(0.0, v * headway + v * dv / (2.0 * np.sqrt(a * b)))
    interaction = np.where(np.isfinite(gap), (s_star / np.maximum(gap, MIN_GAP_M)) ** 2, 0.0)
    return free_road(v, v0, a, b) - a * interaction


def idm_accel_scalar(
    v: float, v0: float, gap: float, dv: float, a: float, b: float, headway: float, s0: float
) -> float:
    """The same model for one agent in plain Python (the benchmark's per-agent peer)."""
    v0 = max(v0, 0.1)
    slow = max(b, B_SLOW_DOWN)
    free = a * (1.0 - (v / v0) ** DELTA) if v <= v0 else -slow * (1.0 - (v0 / max(v, 1e-6)) ** (a * DELTA / slow))
    if gap == float("inf"):
        return free
    s_star = s0 + max(0.0, v * headway + v * dv / (2.0 * (a * b) ** 0.5))
    return free - a * (s_star / max(gap, MIN_GAP_M)) ** 2
