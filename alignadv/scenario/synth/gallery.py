"""Gallery of the road families: one rendered PNG per family of a synthesised data set.

`python -m alignadv.scenario.synth.gallery DATASET_DIR docs/gallery` picks, per road family, the
first scenario (in index order) of the most telling kind - a left turn at the junctions, the SDC on
the ramp at the merge, a multi-lane road for the corridors - and draws it with the project renderer
(`alignadv.scenario.render.render_scenario`, adversary candidate highlighted) at frame `FRAME`. It
writes only into the folder it is given.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path

from alignadv.scenario.types import Scenario

FRAME: int = 30
"""Frame drawn (2 s after current_index): the junction manoeuvres are under way ..."""
FRAMES: dict[str, int] = {"merge": 10}
"""... except where the current frame tells more (the SDC still on the ramp)."""

PREFERRED: dict[str, dict[str, str]] = {
    "intersection": {"sdc_route_movement": "left"},
    "t_junction": {"sdc_route_movement": "left"},
    "merge": {"sdc_route_movement": "ramp", "road_type": "urban"},
    "straight": {"lanes_per_direction": "3", "road_type": "urban"},
    "curved": {"lanes_per_direction": "2"},
}
"""Per family, the metadata the preferred example has."""


def pick(scenarios: Iterable[Scenario]) -> dict[str, Scenario]:
    """One scenario per road family: the first with the preferred metadata, else the first at all."""
    first: dict[str, Scenario] = {}
    best: dict[str, Scenario] = {}
    for s in scenarios:
        fam = s.metadata.get("road_family", "real")
        first.setdefault(fam, s)
        want = PREFERRED.get(fam, {})
        if fam not in best and all(s.metadata.get(k) == v for k, v in want.items()):
            best[fam] = s
    return {fam: best.get(fam, s) for fam, s in sorted(first.items())}


def write_gallery(scenarios: Iterable[Scenario], out_dir: Path | str) -> list[Path]:
    """Render `pick(scenarios)` to out_dir/<family>.png; returns the paths written."""
    from alignadv.scenario.render import render_scenario

    out = Path(out_dir)
    return [render_scenario(s, out / f"{fam}.png", frame=FRAMES.get(fam, FRAME)) for fam, s in pick(scenarios).items()]


def main(argv: list[str] | None = None) -> int:
    from alignadv.scenario.dataset import iter_dataset

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m alignadv.scenario.synth.gallery DATASET_DIR OUT_DIR", file=sys.stderr)
        return 2
    for path in write_gallery(iter_dataset(args[0]), args[1]):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
