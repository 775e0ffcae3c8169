"""`alignadv render`: draw a scenario (PNG) or its logged motion (GIF).

SCENARIO is a `.pb` scenario file, a ScenarioNet `.pkl` (restricted unpickler) or a dataset folder
(with `--id`, else its first scenario), loaded through `alignadv.scenario.dataset.load_scenario`.
Output goes to `--out` (default `<runs_dir>/render`) as `<id>.png` and, with `--gif`, `<id>.gif`.
`--view follow` (default) frames a `--size` m window (80 m) that moves with the SDC, so cars stay
readable on long roads; `--view full` shows the whole logged path at once (capped at 270 m);
ids are checked when the scenario is loaded and each output path is resolved and must stay inside
`--out` (`folders.inside`). The written paths are printed one per line, or as one JSON document
with `--json`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from alignadv.cli.common import print_json
from alignadv.errors import DatasetError
from alignadv.settings import get_settings, resolve_path


def default_out_dir() -> Path:
    """`<runs_dir>/render`, with runs_dir resolved like every other settings path."""
    return resolve_path(get_settings().runs_dir) / "render"


def render(
    scenario: Annotated[
        Path, typer.Argument(metavar="SCENARIO", help="A .pb scenario, a ScenarioNet .pkl, or a dataset folder.")
    ],
    scenario_id: Annotated[
        str | None, typer.Option("--id", help="Scenario id inside a dataset folder (default: the first).")
    ] = None,
    gif: Annotated[bool, typer.Option("--gif", help="Also write an animation of the whole log.")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Output folder (default: <runs_dir>/render).")] = None,
    frame: Annotated[
        int | None, typer.Option("--frame", help="Frame of the PNG (default: the scenario's current_index).")
    ] = None,
    view: Annotated[
        str, typer.Option("--view", help="'follow': a --size m window that moves with the SDC; 'full': the whole path.")
    ] = "follow",
    size: Annotated[float, typer.Option("--size", metavar="METRES", help="Side of the follow window.")] = 80.0,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON document with the paths.")] = False,
) -> None:
    """Render a scenario to PNG (and GIF with --gif); highlights the adversary candidate."""
    from alignadv.scenario.dataset import load_scenario
    from alignadv.scenario.folders import inside
    from alignadv.scenario.render import render_gif, render_scenario
    from alignadv.scenario.render_view import check_view
    from alignadv.scenario.stats import adversary_candidate

    check_view(view, size)
    if not scenario.exists():
        raise DatasetError(f"{scenario}: no such file or folder")
    s = load_scenario(scenario, scenario_id)
    out_dir = out if out is not None else default_out_dir()
    candidate = adversary_candidate(s)
    png_out, gif_out = inside(out_dir, f"{s.id}.png"), inside(out_dir, f"{s.id}.gif")
    png = render_scenario(s, png_out, frame=frame, highlight=candidate, view=view, size_m=size)
    gif_path = render_gif(s, gif_out, highlight=candidate, view=view, size_m=size) if gif else None
    if json_output:
        print_json(
            {
                "scenario_id": s.id,
                "source": s.source,
                "frame": s.current_index if frame is None else frame,
                "view": view,
                "size_m": size if view == "follow" else None,
                "adversary_candidate": None if candidate is None else s.agents.ids[candidate],
                "png": str(png),
                "gif": None if gif_path is None else str(gif_path),
            }
        )
        return
    for path in (png, gif_path):
        if path is not None:
            typer.echo(str(path))
