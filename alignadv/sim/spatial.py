"""A uniform-grid index of static segments, so a step tests only the segments near each ego.

Each segment is registered in every cell of size `cell` (m) that its bounding box, inflated by
`inflate` (m), overlaps. A box whose centre lies in cell c and whose half diagonal (plus any line
half width) is at most `inflate` can only touch segments registered in c, so querying the one
cell of the ego centre is exact, not approximate. The per-row tables are packed into one sorted
key array over all rows (key = row, ix, iy), so B lookups are a single `np.searchsorted`.
This module holds no simulation semantics; it must never drop a segment a query could touch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

GRID_CELL_M = 4.0
"""Cell edge length of the boundary grid, metres."""
GRID_INFLATE_M = 3.0
"""Registration margin of the boundary grid, metres: the largest ego half diagonal + line half width
it serves exactly (MetaDrive's box 2.44 m, Waymo SDC box 2.88 m, + 0.0375 m); larger boxes fall back
to testing every segment."""
_OFF = 1 << 15  # cell coordinates are stored as ix + _OFF in 16 bits (±262 km at 8 m cells)


def _pack(row: NDArray[np.int64], ix: NDArray[np.int64], iy: NDArray[np.int64]) -> NDArray[np.int64]:
    return (row << 32) | ((ix + _OFF) << 16) | (iy + _OFF)


def cell_members(
    segs: NDArray[np.float32], cell: float = GRID_CELL_M, inflate: float = GRID_INFLATE_M
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int32]]:
    """One row's table: (cell ix int64[C], cell iy int64[C], members int32[C, K] segment indices, −1 padded)."""
    if not len(segs):
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.full((0, 1), -1, np.int32)
    lo = np.floor((segs.min(axis=1) - inflate) / cell).astype(np.int64)
    hi = np.floor((segs.max(axis=1) + inflate) / cell).astype(np.int64)
    nx, ny = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
    counts = nx * ny
    seg = np.repeat(np.arange(len(segs)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = lo[seg, 0] + local // ny[seg]
    iy = lo[seg, 1] + local % ny[seg]
    key = _pack(np.zeros_like(ix), ix, iy)
    order = np.lexsort((seg, key))
    key, seg = key[order], seg[order]
    uniq, first, per_cell = np.unique(key, return_index=True, return_counts=True)
    members = np.full((len(uniq), int(per_cell.max())), -1, dtype=np.int32)
    slot = np.arange(len(key)) - np.repeat(first, per_cell)
    members[np.repeat(np.arange(len(uniq)), per_cell), slot] = seg
    return ((uniq >> 16) & 0xFFFF) - _OFF, (uniq & 0xFFFF) - _OFF, members


@dataclass(frozen=True, eq=False)
class SegmentGrid:
    """Cell tables of B rows, packed.

    keys:    int64[C], sorted packed (row, ix, iy) of every non-empty cell.
    members: int32[C, K], segment slots of each cell (into the row's padded segment arrays), −1 padding at the end.
    counts:  int32[C], listed segments per cell (a query returns only as many columns as its fullest cell).
    cell, inflate: metres (module docstring).
    """

    keys: NDArray[np.int64]
    members: NDArray[np.int32]
    counts: NDArray[np.int32]
    cell: float = GRID_CELL_M
    inflate: float = GRID_INFLATE_M

    def __post_init__(self) -> None:
        for value in (self.keys, self.members, self.counts):
            value.setflags(write=False)

    @classmethod
    def stack(
        cls,
        tables: list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int32]]],
        cell: float = GRID_CELL_M,
        inflate: float = GRID_INFLATE_M,
    ) -> SegmentGrid:
        """Pack per-row `cell_members` tables (row r = tables[r]) built with the same cell and inflate."""
        k = max([t[2].shape[1] for t in tables] + [1])
        keys = [_pack(np.full(len(ix), r, np.int64), ix, iy) for r, (ix, iy, _) in enumerate(tables)]
        members = [np.pad(m, ((0, 0), (0, k - m.shape[1])), constant_values=-1) for _, _, m in tables]
        all_keys = np.concatenate(keys) if keys else np.zeros(0, np.int64)
        all_members = np.concatenate(members) if members else np.zeros((0, k), np.int32)
        if not len(all_keys):  # keep one sentinel cell so lookups never index an empty array
            all_keys, all_members = np.array([-1], np.int64), np.full((1, k), -1, np.int32)
        counts = (all_members >= 0).sum(axis=1).astype(np.int32)
        return cls(keys=all_keys, members=all_members.astype(np.int32), counts=counts, cell=cell, inflate=inflate)

    def query(self, rows: NDArray[np.integer], xy: NDArray[np.float32]) -> NDArray[np.int32]:
        """Segment slots int32[B, K] (−1 padding) listed in the cell of each point xy [B, 2] of batch row `rows` [B]."""
        cell = np.floor(np.asarray(xy, np.float64) / self.cell).astype(np.int64)
        key = _pack(np.asarray(rows, np.int64), cell[:, 0], cell[:, 1])
        pos = np.minimum(np.searchsorted(self.keys, key), len(self.keys) - 1)
        found = self.keys[pos] == key
        width = max(1, int(np.max(np.where(found, self.counts[pos], 0), initial=0)))
        return np.where(found[:, None], self.members[pos, :width], -1)

    def take_rows(self, rows: NDArray[np.integer]) -> SegmentGrid:
        """The grid of a batch made of `rows` (renumbered 0..len(rows)-1)."""
        rows = np.asarray(rows, np.int64)
        row_of = self.keys >> 32  # keys are sorted, so each row's cells are one contiguous run
        lo = np.searchsorted(row_of, rows, side="left")
        n = np.searchsorted(row_of, rows, side="right") - lo
        idx = np.repeat(lo - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
        keys = (self.keys[idx] & 0xFFFFFFFF) | (np.repeat(np.arange(len(rows), dtype=np.int64), n) << 32)
        members = self.members[idx]
        if not len(keys):
            keys, members = np.array([-1], np.int64), np.full((1, self.members.shape[1]), -1, np.int32)
        counts = (members >= 0).sum(axis=1).astype(np.int32)
        return SegmentGrid(keys=keys, members=members, counts=counts, cell=self.cell, inflate=self.inflate)
