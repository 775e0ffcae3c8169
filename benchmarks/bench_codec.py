"""Codec throughput: protobuf encode/decode MB/s and bytes per scenario, against pickle as the peer.

Scenarios are the real ScenarioNet files (imported with our importer) when present, else
synthesised ones; the peer is `pickle.dumps/loads` of the same Scenario objects in the same run.
"""

from __future__ import annotations

import pickle
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from alignadv.scenario.codec import decode_scenario, encode_scenario
from alignadv.scenario.types import Scenario
from alignadv.settings import get_settings


def _scenarios(quick: bool) -> tuple[list[Scenario], str]:
    real = get_settings().real_data_dir()
    if real is not None:
        from alignadv.scenario.scenarionet import read_scenarionet_file

        files = sorted(real.rglob("*.pkl"))[: 4 if quick else None]
        return [read_scenarionet_file(f) for f in files], f"real ScenarioNet files ({len(files)})"
    from alignadv.scenario.synth.generate import synthesize

    n = 8 if quick else 48
    return list(synthesize(n, seed=0)), f"synthesised scenarios ({n})"


def _best_rate(fn: Callable[[], Any], nbytes: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return nbytes / best / 1e6


def run(quick: bool = False) -> dict[str, Any]:
    scenarios, label = _scenarios(quick)
    repeats = 2 if quick else 5
    blobs = [encode_scenario(s) for s in scenarios]
    pickles = [pickle.dumps(s, protocol=5) for s in scenarios]
    nbytes = sum(map(len, blobs))
    enc = _best_rate(lambda: [encode_scenario(s) for s in scenarios], nbytes, repeats)
    dec = _best_rate(lambda: [decode_scenario(b) for b in blobs], nbytes, repeats)
    pnbytes = sum(map(len, pickles))
    penc = _best_rate(lambda: [pickle.dumps(s, protocol=5) for s in scenarios], pnbytes, repeats)
    pdec = _best_rate(lambda: [pickle.loads(b) for b in pickles], pnbytes, repeats)
    sizes = np.array([len(b) for b in blobs])
    return {
        "data": label,
        "scenarios": len(scenarios),
        "bytes_per_scenario": {"mean": int(sizes.mean()), "min": int(sizes.min()), "max": int(sizes.max())},
        "pickle_bytes_per_scenario_mean": int(np.mean([len(p) for p in pickles])),
        "encode_MB_s": round(enc, 1),
        "decode_MB_s": round(dec, 1),
        "peer_pickle_encode_MB_s": round(penc, 1),
        "peer_pickle_decode_MB_s": round(pdec, 1),
        "encode_ratio_vs_pickle": round(enc / penc, 3),
        "decode_ratio_vs_pickle": round(dec / pdec, 3),
        "note": "decode includes full validation of every array; pickle does none",
        "headline": (
            f"encode {enc:.0f} MB/s ({enc / penc:.2f}x pickle), decode {dec:.0f} MB/s ({dec / pdec:.2f}x pickle), "
            f"{int(sizes.mean()) // 1024} KiB/scenario"
        ),
    }
