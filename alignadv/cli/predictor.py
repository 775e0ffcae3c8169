"""`alignadv predictor ...`: the capability predictor's jobs (paper §4.3). Today: `probes` (S_probe, §4.3.1).

Writes under `runs/predictor/...`; `--publish` writes `results/predictor/...` instead (records change on
purpose only).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from alignadv.cli.common import err_console, print_json
from alignadv.errors import DatasetError
from alignadv.settings import get_settings, resolve_path

app = typer.Typer(help="The capability predictor: probe states, fingerprints (paper §4.3).", no_args_is_help=True)

RESULTS = Path("results/predictor")
DEFAULT_POLICIES = ("results/rl/log_replay/bundle", "results/experts/e1/bundle", "results/experts/e2/bundle")


def register(parent: typer.Typer) -> None:
    """Add `predictor ...` to the `alignadv` app."""
    parent.add_typer(app, name="predictor")


@app.command("probes")
def probes_command(
    policy: Annotated[
        list[Path] | None, typer.Option("--policy", help="Policy bundle whose rollouts make D_state (repeatable).")
    ] = None,
    dataset_dir: Annotated[
        Path | None, typer.Option(help="Scenarios to roll out (default: the synthesised default set's split).")
    ] = None,
    split: Annotated[str, typer.Option(help="Split of the scenarios, or 'all' (never the real test files).")] = "train",
    m: Annotated[int, typer.Option(help="M, probe states.", min=2)] = 149,
    n_rep: Annotated[int, typer.Option(help="K-Means centroids among them (the rest: lowest TTC).", min=1)] = 100,
    seed: Annotated[int, typer.Option(help="K-Means and t-SNE seed.")] = 0,
    out: Annotated[Path | None, typer.Option(help="Output folder (default: runs/predictor/probes).")] = None,
    publish: Annotated[bool, typer.Option("--publish", help="Write to results/predictor/probes instead.")] = False,
    json_output: Annotated[bool, typer.Option("--json", help="Print exactly one JSON document.")] = False,
) -> None:
    """Select the probe states S_probe from the states several policies meet (K-Means ∪ lowest TTC)."""
    from alignadv.predictor.state_data import build_probes, collect_states

    bundles = [resolve_path(p) for p in (policy or [Path(p) for p in DEFAULT_POLICIES])]
    missing = [str(b) for b in bundles if not b.is_dir()]
    if missing:
        raise DatasetError(f"no policy bundle at {missing[0]} (train one: alignadv train --config ...)")
    if dataset_dir is not None:
        from alignadv.scenario.dataset import load_dataset
        from alignadv.sim.env_pool import dataset_folder

        scenarios = list(load_dataset(dataset_folder(dataset_dir), split=None if split == "all" else split))
        source = f"{dataset_dir} ({split})"
    else:
        from alignadv.scenario.synth.default_set import synth_split

        scenarios = list(synth_split(480, 0, split))
        source = f"synthesised default set, 480 seed 0 ({split})"
    if not json_output:
        err_console.print(f"rolling out {len(bundles)} policies on {len(scenarios)} scenarios of {source} ...")
    default = resolve_path(get_settings().runs_dir) / "predictor" / "probes"
    target = resolve_path(RESULTS / "probes") if publish else (out or default)
    summary = build_probes(collect_states(bundles, scenarios), target, m=m, n_rep=n_rep, seed=seed,
                           meta={"scenarios": source, "observation": "cat"})  # fmt: skip
    summary["out"] = str(target)
    if json_output:
        print_json(summary)
        return
    err_console.print(
        f"{summary['m']} probe states ({summary['n_rep']} centroids + {summary['n_crit']} lowest-TTC, critical TTC "
        f"<= {summary['crit_ttc_max_s']:.2f} s) from {summary['d_state']} states -> {target}/probes.npz, probes.png"
    )
