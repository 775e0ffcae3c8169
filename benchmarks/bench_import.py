"""ScenarioNet import throughput (scenarios/s) on the real files, against plain `pickle` as the peer.

Ours: `read_scenarionet_file` = restricted unpickle + normalisation into a validated `Scenario`,
and, as a breakdown, the restricted unpickle alone. Peer, in the same run and on the same bytes:
`pickle.loads` of the same files. PEER ONLY: plain pickle is used here because these shipped files
are trusted benchmark inputs; the project itself never calls plain `pickle.load` on scenario files.
"""

from __future__ import annotations

import pickle
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from alignadv.scenario.scenarionet import read_scenarionet_file
from alignadv.scenario.unpickle import restricted_loads
from alignadv.settings import get_settings


def _best_seconds(fn: Callable[[], Any], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _trusted_plain_pickle(blobs: list[bytes]) -> list[Any]:
    """The peer: plain pickle on the shipped, trusted benchmark files (never done outside this file)."""
    return [pickle.loads(b) for b in blobs]  # trusted benchmark input, peer measurement only


def run(quick: bool = False) -> dict[str, Any]:
    real = get_settings().real_data_dir()
    if real is None:
        return {"skipped": f"real ScenarioNet data not found at {get_settings().scenarionet_dir}"}
    files: list[Path] = sorted(real.rglob("*.pkl"))[: 4 if quick else None]
    if not files:
        return {"skipped": f"no .pkl files under {real}"}
    repeats = 2 if quick else 5
    blobs = [f.read_bytes() for f in files]
    n = len(files)
    ours = _best_seconds(lambda: [read_scenarionet_file(f) for f in files], repeats)
    restricted = _best_seconds(
        lambda: [restricted_loads(b, str(f)) for b, f in zip(blobs, files, strict=True)], repeats
    )
    plain = _best_seconds(lambda: _trusted_plain_pickle(blobs), repeats)
    ours_rate, restricted_rate, plain_rate = n / ours, n / restricted, n / plain
    return {
        "data": f"real ScenarioNet files ({n})",
        "scenarios": n,
        "megabytes": round(sum(map(len, blobs)) / 1e6, 2),
        "import_scenarios_per_s": round(ours_rate, 2),
        "restricted_unpickle_scenarios_per_s": round(restricted_rate, 2),
        "peer_plain_pickle_scenarios_per_s": round(plain_rate, 2),
        "import_ratio_vs_plain_pickle": round(ours_rate / plain_rate, 3),
        "restricted_unpickle_ratio_vs_plain_pickle": round(restricted_rate / plain_rate, 3),
        "normalisation_share_of_import": round(max(ours - restricted, 0.0) / ours, 3),
        "note": "peer = plain pickle.loads of the same trusted files (benchmark only); ours includes file reads",
        "headline": (
            f"import {ours_rate:.1f} scenarios/s ({ours_rate / plain_rate:.2f}x plain pickle), "
            f"restricted unpickle {restricted_rate / plain_rate:.2f}x plain pickle"
        ),
    }
