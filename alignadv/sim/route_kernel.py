"""Compiled (numba) inner loops of the simulator, bit-for-bit the float32 formulas of their NumPy oracles.

`localize_rows`: the nearest-segment projection of `route.localize` — per point, every real segment of
its row in index order, clamped distance² = lat² + over², the first minimum — with the same float32
operations in the same order as `geometry.project_on_segments` (no fused multiply-add: numba leaves
fastmath off), so long / lat / rc equal the NumPy formulation exactly (tests/unit/sim/test_route.py).
One call per step replaces a grid query plus ~30 array operations; at B = 1 it is a few microseconds.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def segment_at(flat_end, count, r, nseg, span, s):
    """Index of the first segment of route row r whose end arclength exceeds s (searchsorted side="right"
    within the row), clipped to the last real segment: `route.heading_at` / `context.route_points`."""
    key = r * span + s
    lo, hi = r * nseg, r * nseg + nseg
    while lo < hi:
        mid = (lo + hi) // 2
        if flat_end[mid] <= key:
            lo = mid + 1
        else:
            hi = mid
    return min(lo - r * nseg, max(count[r] - 2, 0))


@njit(cache=True)
def localize_rows(
    rows, xy, seg_start, seg_dir, seg_len, seg_cum, seg_mask, seg_heading, count, length, flat_end, span, guard,
    out_long, out_lat, out_heading, out_rc_raw, out_rc,
):  # fmt: skip
    """Project xy float32[B, 2] on the reference lines of route rows `rows` [B] (route.localize's contract)."""
    nseg = seg_len.shape[1]
    zero, one = np.float32(0.0), np.float32(1.0)
    for b in range(rows.shape[0]):
        r = rows[b]
        px, py = xy[b, 0], xy[b, 1]
        best, best_d2 = 0, np.float32(np.inf)
        for s in range(nseg):
            if not seg_mask[r, s]:
                continue
            dx = px - seg_start[r, s, 0]
            dy = py - seg_start[r, s, 1]
            along = dx * seg_dir[r, s, 0] + dy * seg_dir[r, s, 1]
            lat = dy * seg_dir[r, s, 0] - dx * seg_dir[r, s, 1]
            over = along - min(max(along, zero), seg_len[r, s])
            d2 = lat * lat + over * over
            if d2 < best_d2:
                best, best_d2 = s, d2
        dx = px - seg_start[r, best, 0]
        dy = py - seg_start[r, best, 1]
        along = dx * seg_dir[r, best, 0] + dy * seg_dir[r, best, 1]
        left = dy * seg_dir[r, best, 0] - dx * seg_dir[r, best, 1]
        long = seg_cum[r, best] + along
        rc_raw = long / max(length[r], guard)
        out_long[b], out_lat[b], out_rc_raw[b] = long, -left, rc_raw
        out_rc[b] = min(max(rc_raw, zero), one)
        # heading_theta_at(long): the first segment whose end arclength exceeds long (searchsorted right)
        out_heading[b] = seg_heading[r, segment_at(flat_end, count, r, nseg, span, np.float64(long))]
