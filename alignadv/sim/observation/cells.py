"""Which line segments can a detector at a given ego position hit: an exact per-cell candidate index.

The plane is cut into square cells of `cell_m` metres. For every cell near a scenario's reference
route, the cell's members are the segments within `range + half diagonal + line half width` of
the cell centre: any segment a beam from anywhere in that cell can reach within `range` is listed,
so a query never misses a segment. An ego in a cell that is not listed (far off its route, which
an episode survives only when out-of-road termination is off) falls back to all of its row's
segments. All rows' tables are packed into one sorted int64 key array (row, ix, iy) and one flat
member array (CSR), so B queries are one `np.searchsorted` and one ragged expansion, and the
detector then tests ~the segments within reach instead of every padded one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

CELL_M = 20.0
"""Cell edge (m)."""
ROUTE_BAND_M = 25.0
"""Cells whose centre lies within this distance of the (extended) reference route are listed (m)."""
_OFF = 1 << 20


def _key(row: NDArray[np.int64], ix: NDArray[np.int64], iy: NDArray[np.int64]) -> NDArray[np.int64]:
    return (row << 42) | ((ix + _OFF) << 21) | (iy + _OFF)


def _point_segment_dist(p: NDArray[np.float64], seg: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distances float64[P, S] from points [P, 2] to segments [S, 2, 2]."""
    a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
    rel = p[:, None, :] - a[None]
    u = np.clip((rel * d[None]).sum(-1) / np.maximum((d * d).sum(-1), 1e-12)[None], 0.0, 1.0)
    diff = rel - u[..., None] * d[None]
    return np.sqrt((diff * diff).sum(-1))


def route_cells(route: NDArray[np.floating], cell_m: float, band_m: float) -> NDArray[np.int64]:
    """Cells (ix, iy) int64[C, 2] whose centre is within band_m of the route extended 30 m at both ends."""
    r = np.asarray(route, dtype=np.float64).reshape(-1, 2)
    if len(r) > 1:
        d0, d1 = r[1] - r[0], r[-1] - r[-2]
        ext = [r[0] - 30.0 * d0 / max(np.hypot(*d0), 1e-9), r[-1] + 30.0 * d1 / max(np.hypot(*d1), 1e-9)]
        r = np.concatenate([ext[:1], r, ext[1:]])
    lo = np.floor((r.min(0) - band_m) / cell_m).astype(np.int64)
    hi = np.floor((r.max(0) + band_m) / cell_m).astype(np.int64)
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    cells = np.stack([gx.ravel(), gy.ravel()], axis=1)
    centres = (cells + 0.5) * cell_m
    path = np.stack([r[:-1], r[1:]], axis=1) if len(r) > 1 else np.stack([r, r], axis=1)
    near = np.zeros(len(cells), dtype=bool)
    for start in range(0, len(cells), 4096):  # bounded memory: cells x route segments
        near[start : start + 4096] = _point_segment_dist(centres[start : start + 4096], path).min(1) <= band_m
    return cells[near]


@dataclass(frozen=True, eq=False)
class CellIndex:
    """Packed candidate lists of M rows.

    keys:    int64[C] sorted (row, ix, iy) of every listed cell; the row's fallback entry uses ix = iy = -_OFF.
    start:   int64[C] offset of each cell's members in `members`; count: int64[C] their number.
    members: int64[total], segment indices (row * stride + slot, see `build`).
    """

    keys: NDArray[np.int64]
    start: NDArray[np.int64]
    count: NDArray[np.int64]
    members: NDArray[np.int64]
    cell_m: float

    @classmethod
    def build(cls, segments: list[NDArray[np.float32]], routes: list[NDArray[np.floating]], reach_m: float,
              stride: int = 0, cell_m: float = CELL_M, band_m: float = ROUTE_BAND_M) -> CellIndex:  # fmt: skip
        """Index row r's segments float32[S_r, 2, 2] around routes[r]; reach_m = detector range + line half width.

        stride: members are stored as row * stride + slot (flat indices into padded [M, stride] arrays).
        """
        keys, lists = [], []
        radius = reach_m + cell_m * np.sqrt(0.5)
        for row, (seg, route) in enumerate(zip(segments, routes, strict=True)):
            cells = route_cells(route, cell_m, band_m) if len(seg) else np.zeros((0, 2), np.int64)
            seg64 = np.asarray(seg, dtype=np.float64)
            for start in range(0, len(cells), 1024):
                part = cells[start : start + 1024]
                centres = ((part + 0.5) * cell_m).astype(np.float64)
                ok = _point_segment_dist(centres, seg64) <= radius
                keys.append(_key(np.full(len(part), row, np.int64), part[:, 0], part[:, 1]))
                lists += [np.flatnonzero(m) + row * stride for m in ok]
            keys.append(_key(np.array([row], np.int64), np.array([-_OFF]), np.array([-_OFF])))
            lists.append(np.arange(len(seg)) + row * stride)
        all_keys = np.concatenate(keys)
        order = np.argsort(all_keys, kind="stable")
        lists = [lists[i] for i in order]
        count = np.array([len(x) for x in lists], dtype=np.int64)
        members = np.concatenate(lists).astype(np.int64) if lists else np.zeros(0, np.int64)
        return cls(keys=all_keys[order], start=np.cumsum(count) - count, count=count, members=members,
                   cell_m=cell_m)  # fmt: skip

    def query(self, rows: NDArray[np.integer], xy: NDArray[np.float32]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Candidates of B egos at xy [B, 2] playing rows [B]: (ego index int64[P], member int64[P])."""
        row64: NDArray[np.int64] = np.asarray(rows, dtype=np.int64)
        cell = np.floor(np.asarray(xy, np.float64) / self.cell_m).astype(np.int64)
        key = _key(row64, cell[:, 0], cell[:, 1])
        pos = np.minimum(np.searchsorted(self.keys, key), len(self.keys) - 1)
        miss = self.keys[pos] != key
        if miss.any():  # fall back to the row's full list
            fb = _key(row64[miss], np.full(int(miss.sum()), -_OFF), np.full(int(miss.sum()), -_OFF))
            pos[miss] = np.searchsorted(self.keys, fb)
        count, start = self.count[pos], self.start[pos]
        ends = np.cumsum(count)
        ego = np.repeat(np.arange(len(row64)), count)
        flat = np.arange(int(ends[-1]) if len(ends) else 0) - np.repeat(ends - count - start, count)
        return ego, self.members[flat]
