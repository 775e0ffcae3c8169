"""Off-street parking lots: rows of perpendicular stalls beside a road, partly occupied by parked cars.

Real urban logs (WOMD) are full of parked vehicles - over half of all vehicle frames stand still,
and side-by-side parked cars give the many 2.5-4 m nearest-neighbour distances. A lot is two rows of
stalls (2.6 m wide, 5.5 m deep) facing a 7 m aisle, starting `setback` metres beyond the curb (behind
the sidewalk). Adds parking slots to a Network; never simulates.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.geometry import boxes_overlap
from alignadv.scenario.synth.network import Network

STALL_WIDTH_M: float = 2.6
"""Metres between stall centres along a row (US standard 2.6-2.7 m)."""
STALL_DEPTH_M: float = 5.5
"""Metres of a stall perpendicular to the aisle."""
AISLE_M: float = 7.0
"""Metres of the two-way aisle between the rows."""


def add_parking_lot(net: Network, rng: np.random.Generator, start: NDArray[np.float64], along: NDArray[np.float64],
                    outward: NDArray[np.float64], length: float, setback: float, occupancy: float) -> None:  # fmt: skip
    """Two stall rows of `length` metres from `start` (on the curb) along unit vector `along`, on the
    side of unit vector `outward`; each stall holds a car with probability `occupancy`."""
    along, outward = np.asarray(along, dtype=np.float64), np.asarray(outward, dtype=np.float64)
    stalls = int(length // STALL_WIDTH_M)
    rows = ((setback + 0.5 * STALL_DEPTH_M, outward), (setback + 1.5 * STALL_DEPTH_M + AISLE_M, -outward))
    for depth, facing in rows:
        for k in range(stalls):
            if rng.random() < occupancy:
                centre = start + (k + 0.5) * STALL_WIDTH_M * along + depth * outward
                nose = facing if rng.random() < 0.8 else -facing  # most cars park nose-in
                net.parking.append((centre, float(np.arctan2(nose[1], nose[0]))))


def non_overlapping(
    centre: NDArray[np.float64], heading: NDArray[np.float64], size: NDArray[np.float64], margin: float = 0.3
) -> NDArray[np.bool_]:
    """Which parked cars to keep (bool[P]) so that no two boxes come within `margin` metres of each
    other: greedily in order, a car is dropped if it overlaps an earlier kept one (lots can overlap
    curb parking or each other where they were drawn close together).

    centre: float[P, 2] m; heading: float[P] rad; size: float[P, 2] (length, width) m.
    """
    n = len(centre)
    keep = np.ones(n, dtype=bool)
    if n < 2:
        return keep
    i, j = np.triu_indices(n, 1)
    near = np.linalg.norm(centre[i] - centre[j], axis=1) < 0.5 * (np.hypot(*size[i].T) + np.hypot(*size[j].T)) + margin
    i, j = i[near], j[near]
    grown = size + 2.0 * margin
    hit = boxes_overlap(centre[i], heading[i], grown[i], centre[j], heading[j], size[j])
    for a, b in zip(i[hit], j[hit], strict=False):  # few pairs; order matters (greedy), so a short loop
        if keep[a] and keep[b]:
            keep[b] = False
    return keep
