"""Compare MetaDrive's replay of exported adversarial variants with our log-replay crash check (issue 14).

    python benchmarks/metadrive/variant_check.py GENERATION_JSON EXPORT_DIR MD_JSON --out OUT.json

GENERATION_JSON is `alignadv generate --json`'s document (which agent is each variant's adversary), EXPORT_DIR
its `--export-scenarionet` folder, MD_JSON `replay_check.py --mode replay` on that folder. Ours: the SDC's logged
boxes against the adversary's new track at every future frame (`generator.quality`'s log-replay check); theirs:
MetaDrive's vehicle-crash flag of the replayed SDC. Runs in the project venv.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from alignadv.generator.generate import EGO_HALF, logged_prior
from alignadv.generator.selection import collision_probabilities, poses
from alignadv.scenario.scenarionet import read_scenarionet_file


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("generation", type=Path)
    ap.add_argument("export", type=Path)
    ap.add_argument("metadrive", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    gen = json.loads(args.generation.read_text())
    adversary = {r["variant_id"]: r["adversary_id"] for r in gen["rows"] if not r["kept_base"]}
    md = json.loads(args.metadrive.read_text())["datasets"][0]
    episodes = {e["id"]: e for e in md["modes"]["replay"]["episodes"] if e.get("ok", True)}
    rows = []
    for path in sorted(args.export.glob("*.pkl")):
        if path.name.startswith("dataset_"):
            continue
        s = read_scenarionet_file(path)
        a, c = s.agents.ids.index(adversary[s.id]), s.current_index
        xy = s.agents.position[a, c + 1 :].astype(np.float64)
        half = (float(s.agents.size[a, 0]) / 2, float(s.agents.size[a, 1]) / 2)
        track = poses(xy, float(s.agents.heading[a, c]))[None]
        p, _ = collision_probabilities(track, logged_prior(s, len(xy)), half, EGO_HALF, check_every=1)
        e = episodes.get(s.id)
        rows.append({"id": s.id, "ours_crash": bool(p[0, 0] > 0), "metadrive_ran": e is not None,
                     "metadrive_crash": None if e is None else bool(e["crash_vehicle"])})  # fmt: skip
    ran = [r for r in rows if r["metadrive_ran"]]
    doc = {
        "variants": len(rows), "metadrive_load_failures": len(md.get("load_failures", [])),
        "metadrive_ran": len(ran), "crash_ours": sum(r["ours_crash"] for r in ran),
        "crash_metadrive": sum(bool(r["metadrive_crash"]) for r in ran),
        "crash_agree": sum(r["ours_crash"] == r["metadrive_crash"] for r in ran), "rows": rows,
    }  # fmt: skip
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({k: v for k, v in doc.items() if k != "rows"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
