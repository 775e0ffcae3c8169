"""`alignadv expert eval DATASET`: the experts' solvability verdicts on a scenario set (issue 5).

DATASET is a dataset folder (manifest; `--split` picks one split), a folder of ScenarioNet `.pkl`
files, or one scenario file. Each scenario is evaluated on its unperturbed log and, with
`--candidates K > 0`, on K stand-in adversarial candidates (`alignadv.expert.candidates`) too.
Prints a rich summary (rates of collision, RC >= η_rc, rule / ensemble solvability, expert
disagreements, per-scenario rows) on stderr, or exactly one JSON document on stdout with
`--json`; `--gif` renders the rule expert's rollouts of the first `--gif-limit` scenarios via
`alignadv.sim.render_rollout`, on candidate `--gif-candidate` (0: the unperturbed log), with the
adversary highlighted and named and the title saying what is shown (rule expert rollout, which
candidate, the verdict). Wired into the app by `register(app)`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.table import Table

from alignadv.cli.common import err_console, print_json
from alignadv.errors import DatasetError
from alignadv.scenario.types import Scenario
from alignadv.settings import get_settings, resolve_path

app = typer.Typer(help="Privileged experts: solvability verdicts (paper §4.2).", no_args_is_help=True)


def register(parent: typer.Typer) -> None:
    """Add `expert ...` to the `alignadv` app."""
    parent.add_typer(app, name="expert")


def load_scenarios(path: Path, split: str | None) -> list[Scenario]:
    """Scenarios of a dataset folder, a folder of ScenarioNet .pkl files, or one scenario file."""
    from alignadv.scenario.dataset import load_dataset, load_scenario
    from alignadv.scenario.scenarionet import read_scenarionet_file

    if not path.exists():
        raise DatasetError(f"{path}: no such file or folder")
    if path.is_dir() and not (path / "manifest.json").exists():
        files = sorted(path.rglob("*.pkl"))
        if not files:
            raise DatasetError(f"{path}: neither a dataset (manifest.json) nor a folder of .pkl files")
        return [read_scenarionet_file(f) for f in files]
    return load_dataset(path, split=split) if path.is_dir() else [load_scenario(path)]


def _summary(scenarios: list[Scenario], v: Any, k: int) -> dict[str, Any]:
    rule = v.by_expert["rule"]
    finite = v.min_ttc[np.isfinite(v.min_ttc)]
    return {
        "scenarios": len(scenarios),
        "candidates_per_scenario": k,
        "pairs": int(v.solvable.size),
        "rule_collision_rate": float(rule.collision.mean()),
        "rule_rc_ge_eta_rate": float((rule.route_completion >= 0.85).mean()),
        "rule_solvable_rate": float(rule.solvable.mean()),
        "ensemble_solvable_rate": float(v.solvable.mean()),
        "disagreements": int(v.disagreements),
        "mean_min_ttc_s": float(finite.mean()) if len(finite) else None,
        "per_scenario": [
            {
                "id": s.id,
                "log_collision": bool(rule.collision[i, 0]),
                "log_rc": float(rule.route_completion[i, 0]),
                "log_solvable": bool(v.solvable[i, 0]),
                "solvable_candidates": int(v.solvable[i].sum()),
            }
            for i, s in enumerate(scenarios)
        ],
    }


def _print(doc: dict[str, Any]) -> None:
    totals = Table(title="expert verdicts", title_justify="left", show_header=False, box=None, padding=(0, 2))
    for key in (
        "scenarios",
        "candidates_per_scenario",
        "pairs",
        "rule_collision_rate",
        "rule_rc_ge_eta_rate",
        "rule_solvable_rate",
        "ensemble_solvable_rate",
        "disagreements",
        "mean_min_ttc_s",
    ):
        value = doc[key]
        totals.add_row(key, f"{value:.3f}" if isinstance(value, float) else str(value))
    err_console.print(totals)
    table = Table(title="per scenario (unperturbed log = candidate 0)", title_justify="left", header_style="bold")
    for name in ("id", "collision", "RC", "solvable", "solvable candidates"):
        table.add_column(name, no_wrap=True)
    for r in doc["per_scenario"][:40]:
        table.add_row(
            r["id"],
            str(r["log_collision"]),
            f"{r['log_rc']:.3f}",
            str(r["log_solvable"]),
            str(r["solvable_candidates"]),
        )
    err_console.print(table)


def gif_caption(j: int, adversary: str | None, collision: bool, rc: float, solvable: bool) -> str:
    """What an expert GIF shows: whose rollout, which candidate, the adversary and the rule verdict."""
    which = "candidate 0 (the logged future)" if j == 0 else f"candidate {j} (perturbed future)"
    adv = f"adversary {adversary}" if adversary else "no adversary (no vehicle valid at the current frame)"
    verdict = "solvable" if solvable else "not solvable"
    crash = "collision" if collision else "no collision"
    return f"rule expert rollout · {which} · {adv} · verdict: {verdict} (RC {rc:.2f}, {crash})"


def _gifs(
    scenarios: list[Scenario], cands: list[list[Any]], verdicts: Any, out: Path, limit: int, j: int, view: str,
    size: float,
) -> list[str]:  # fmt: skip
    """The rule expert's rollout on candidate `j` of the first `limit` scenarios, as GIFs under `out`."""
    from alignadv.expert.config import ExpertConfig
    from alignadv.expert.context import ExpertContext
    from alignadv.expert.rule import RuleExpert
    from alignadv.scenario.folders import inside
    from alignadv.scenario.stats import adversary_candidate
    from alignadv.scenario.types import apply_variant
    from alignadv.sim.batch import ScenarioBatch
    from alignadv.sim.render_rollout import record_rollout, render_rollout_gif

    rule = verdicts.by_expert["rule"]
    paths = []
    for i, base in enumerate(scenarios[:limit]):
        variant = cands[i][j]
        s = base if variant is None else apply_variant(base, variant)
        adversary = s.agents.ids.index(variant.adversary_id) if variant is not None else adversary_candidate(s)
        batch = ScenarioBatch.from_scenarios([s])  # the same batch record_rollout builds
        expert = RuleExpert(batch, ExpertContext.build(batch, [s], ExpertConfig()))
        name = None if adversary is None else s.agents.ids[adversary]
        caption = gif_caption(
            j if variant is not None else 0,
            name,
            bool(rule.collision[i, j]),
            float(rule.route_completion[i, j]),
            bool(rule.solvable[i, j]),
        )
        rollout = dataclasses.replace(record_rollout(s, expert), highlight=adversary, caption=caption)
        target = inside(out, f"{base.id}.expert.gif" if j == 0 else f"{base.id}.candidate{j}.expert.gif")
        paths.append(str(render_rollout_gif(rollout, target, view=view, size_m=size)))
    return paths


@app.command("eval")
def eval_command(
    dataset: Annotated[
        Path, typer.Argument(metavar="DATASET", help="Dataset folder, folder of .pkl files, or a file.")
    ],
    split: Annotated[str | None, typer.Option("--split", help="Only this split of a dataset folder.")] = None,
    candidates: Annotated[int, typer.Option("--candidates", help="Stand-in adversarial candidates per scenario.")] = 0,
    ensemble: Annotated[bool, typer.Option("--ensemble/--rule-only", help="Also run the search expert.")] = True,
    gif: Annotated[bool, typer.Option("--gif", help="Render the rule expert's rollouts as GIFs.")] = False,
    gif_limit: Annotated[int, typer.Option("--gif-limit", help="At most this many GIFs.")] = 4,
    gif_candidate: Annotated[
        int, typer.Option("--gif-candidate", min=0, help="Candidate the GIFs show (0: the unperturbed log).")
    ] = 0,
    view: Annotated[
        str, typer.Option("--view", help="'follow': a --size m window that moves with the ego; 'full': the whole path.")
    ] = "follow",
    size: Annotated[float, typer.Option("--size", metavar="METRES", help="Side of the follow window.")] = 80.0,
    out: Annotated[Path | None, typer.Option("--out", help="GIF folder (default: <runs_dir>/expert).")] = None,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON document.")] = False,
) -> None:
    """Evaluate the experts on DATASET and print the solvability summary."""
    from alignadv.expert.candidates import perturbed_candidates
    from alignadv.expert.evaluate import evaluate
    from alignadv.scenario.render_view import check_view

    if gif:
        check_view(view, size)
        if gif_candidate > candidates:
            raise typer.BadParameter(f"{gif_candidate} > --candidates {candidates}", param_hint="--gif-candidate")
    scenarios = load_scenarios(dataset, split)
    cands = [[None, *perturbed_candidates(s, candidates + 1)[1:]] for s in scenarios]
    verdicts = evaluate(scenarios, cands, ensemble=ensemble)
    doc = _summary(scenarios, verdicts, len(cands[0]))
    if gif:
        folder = out if out is not None else resolve_path(get_settings().runs_dir) / "expert"
        doc["gifs"] = _gifs(scenarios, cands, verdicts, folder, gif_limit, gif_candidate, view, size)
    if json_output:
        print_json(doc)
    else:
        _print(doc)
        for p in doc.get("gifs", []):
            typer.echo(p)
