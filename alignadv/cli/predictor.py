"""`alignadv predictor ...`: the capability predictor's jobs (paper §4.3). Today: `probes` (S_probe, §4.3.1).

Writes under `runs/predictor/...`; `--publish` writes `results/predictor/...` instead (records change on
purpose only).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from alignadv.cli.common import err_console, print_json
from alignadv.errors import DatasetError
from alignadv.settings import get_settings, resolve_path

app = typer.Typer(help="The capability predictor: probe states, fingerprints (paper §4.3).", no_args_is_help=True)

RESULTS = Path("results/predictor")
DEFAULT_POLICIES = ("results/rl/log_replay/bundle", "results/experts/e1/bundle", "results/experts/e2/bundle")
EXPERTS = ("results/experts/e1/bundle", "results/experts/e2/bundle")
PROBES = RESULTS / "probes" / "probes.npz"
GENERATOR = Path("results/generation/finetuned/finetuned.pt")
JsonFlag = Annotated[bool, typer.Option("--json", help="Print exactly one JSON document.")]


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


def _solvable_variants(model_path: Path) -> Any:
    """The data set's variant maker: the generator's solvable variant of each scenario that has an adversary."""
    from alignadv.generator.features import adversary_of
    from alignadv.generator.generate import generate
    from alignadv.generator.train import load_model
    from alignadv.scenario.types import AdversarialVariant, Scenario

    model = load_model(model_path)

    def make(batch: list[Scenario]) -> list[AdversarialVariant | None]:
        ok = [s for s in batch if adversary_of(s, model.fcfg) is not None]
        return [g.variant for g in generate(ok, model, "solvable", id_prefix="ds")]

    return make


@app.command("dataset")
def dataset_command(
    run: Annotated[list[Path], typer.Option("--run", help="Training run folder with policies/ (repeatable).")],
    n_base: Annotated[int, typer.Option(help="Base scenarios drawn from the synthesised training split.", min=1)] = 240,
    n_adv: Annotated[int, typer.Option(help="Solvable adversarial variants of them.", min=0)] = 160,
    seed: Annotated[int, typer.Option(help="Seed of the scenario draw.")] = 0,
    probes: Annotated[Path, typer.Option(help="Probe states (alignadv predictor probes).")] = PROBES,
    generator: Annotated[Path, typer.Option(help="Generator checkpoint for the variants.")] = GENERATOR,
    out: Annotated[Path | None, typer.Option(help="Data set folder (default: runs/predictor/dataset).")] = None,
    publish: Annotated[
        bool, typer.Option("--publish", help="Also record its summary as results/predictor/dataset.json.")
    ] = False,
    json_output: JsonFlag = False,
) -> None:
    """Build the offline data set of consecutive checkpoint pairs (resumes: finished checkpoints are kept)."""
    from alignadv.cli.common import track
    from alignadv.predictor.dataset import (
        SCENARIOS_FILE,
        assemble,
        build_run,
        build_scenarios,
        checkpoints,
        load_scenarios,
        save_scenarios,
        summary,
        write_json,
    )  # fmt: skip
    from alignadv.predictor.probes import ProbeSet
    from alignadv.rl.bundle import PolicyBundle

    target = out or resolve_path(get_settings().runs_dir) / "predictor" / "dataset"
    target.mkdir(parents=True, exist_ok=True)
    probe_set = ProbeSet.load(resolve_path(probes))
    experts = [PolicyBundle.load(resolve_path(Path(p))) for p in EXPERTS]
    runs = [checkpoints(resolve_path(r)) for r in run]
    wanted = {"n_base": n_base, "n_adv": n_adv, "seed": seed, "generator": str(generator), "probes": probe_set.digest}
    spec_file = target / "spec.json"
    if spec_file.exists():
        have = json.loads(spec_file.read_text())
        if have != wanted:
            diff = ", ".join(f"{k} {have.get(k)} -> {v}" for k, v in wanted.items() if have.get(k) != v)
            raise DatasetError(f"{target} was built with other settings ({diff}); pass a new --out")
    else:
        write_json(spec_file, wanted)
    scen_file = target / SCENARIOS_FILE
    if scen_file.exists():
        sset = load_scenarios(scen_file)
    else:
        if not json_output:
            err_console.print(f"drawing {n_base} base scenarios and generating up to {n_adv} solvable variants ...")
        sset = build_scenarios(n_base, n_adv, seed, _solvable_variants(resolve_path(generator)),
                               meta={"generator": str(generator)})  # fmt: skip
        save_scenarios(sset, scen_file)
    total = sum(len(c) for c in runs)
    if not json_output:
        err_console.print(f"{len(sset.scenarios)} scenarios ({int(sset.is_adv.sum())} adversarial); "
                          f"{total} checkpoints in {len(runs)} runs -> {target}")  # fmt: skip
    built = 0

    def steps() -> Iterator[bool]:
        for ckpts in runs:
            for _, fresh in build_run(ckpts, sset, probe_set, experts, target):
                yield fresh

    for fresh in track(steps(), total, "rolling out checkpoints", json_output):
        built += int(fresh)
    extra = {"out": str(target), "checkpoints_built": built, "checkpoints": total, "probes": probe_set.digest,
             "probe_m": probe_set.m}  # fmt: skip
    doc = summary(assemble(target, sset), sset) | extra
    write_json(target / "dataset.json", doc)
    if publish:
        from alignadv.settings import REPO_ROOT

        shown = target.resolve().relative_to(REPO_ROOT) if target.resolve().is_relative_to(REPO_ROOT) else target
        write_json(resolve_path(RESULTS) / "dataset.json", doc | {"out": str(shown)})
    if json_output:
        print_json(doc)
        return
    err_console.print(
        f"{doc['pairs']} pairs, {doc['samples']} samples, positive rate {doc['positive_rate']:.3f} "
        f"(base {doc['positive_rate_base']:.3f}, adversarial {doc['positive_rate_adv'] or 0:.3f}) -> {target}"
    )


def _dataset_dir(dataset: Path | None) -> Path:
    path = dataset or resolve_path(get_settings().runs_dir) / "predictor" / "dataset"
    if not (path / "dataset.json").is_file():
        raise DatasetError(f"no built data set in {path} (alignadv predictor dataset --run RUN_DIR ...)")
    return path


def _out_dir(out: Path | None, publish: bool, name: str) -> Path:
    if publish:
        return resolve_path(RESULTS / name)
    return out or resolve_path(get_settings().runs_dir) / "predictor" / name


DatasetOpt = Annotated[Path | None, typer.Option(help="Data set folder (default: runs/predictor/dataset).")]
PublishOpt = Annotated[bool, typer.Option("--publish", help="Write to results/predictor/... instead of runs/.")]


@app.command("table3")
def table3_command(
    dataset: DatasetOpt = None,
    variant: Annotated[list[str] | None, typer.Option("--variant", help="Model variants (default: all).")] = None,
    seeds: Annotated[str, typer.Option(help="Training seeds, comma-separated.")] = "0,1,2",
    epochs: Annotated[int, typer.Option(help="Training epochs (the best val-AUC epoch is kept).", min=1)] = 8,
    batch_size: Annotated[int, typer.Option(help="Mini-batch size.", min=1)] = 256,
    lr: Annotated[float, typer.Option(help="Adam learning rate.")] = 1e-3,
    d_model: Annotated[int, typer.Option(help="Model width.", min=2)] = 64,
    heads: Annotated[int, typer.Option(help="Attention heads.", min=1)] = 4,
    dropout: Annotated[float, typer.Option(help="Dropout.", min=0.0, max=0.9)] = 0.1,
    split_seed: Annotated[int, typer.Option(help="Seed of the pair split.")] = 0,
    out: Annotated[Path | None, typer.Option(help="Output folder (default: runs/predictor/table3).")] = None,
    report_only: Annotated[
        bool, typer.Option("--report-only", help="Tabulate the finished cells only; train nothing.")
    ] = False,
    publish: PublishOpt = False,
    json_output: JsonFlag = False,
) -> None:
    """Table 3: the capability model, its variants and the heuristic baselines on held-out policy pairs."""
    from alignadv.predictor.jobs import run_table3, table3_markdown
    from alignadv.predictor.model import PredictorConfig
    from alignadv.predictor.train import VARIANTS, TrainConfig

    unknown = [v for v in variant or () if v not in VARIANTS]
    if unknown:
        raise DatasetError(f"unknown variant {unknown[0]} (known: {', '.join(VARIANTS)})")
    try:
        seed_list = [int(s) for s in seeds.split(",") if s.strip()]
    except ValueError:
        raise DatasetError(f"--seeds must be integers separated by commas, got {seeds!r}") from None
    probes_dim = 2 * json.loads((_dataset_dir(dataset) / "dataset.json").read_text()).get("probe_m", 149)
    base = PredictorConfig(fingerprint_dim=probes_dim, d_model=d_model, heads=heads, dropout=dropout)
    target = _out_dir(out, publish, "table3")
    log = None if json_output else (lambda line: err_console.print(line, highlight=False))
    tc = TrainConfig(epochs=epochs, batch_size=batch_size, lr=lr)
    doc = run_table3(_dataset_dir(dataset), target, variants=variant or tuple(VARIANTS), seeds=seed_list, base=base,
                     tc=tc, split_seed=split_seed, log=log, train=not report_only)  # fmt: skip
    doc["out"] = str(target)
    if json_output:
        print_json(doc)
        return
    err_console.print(table3_markdown(doc), highlight=False, markup=False)
    err_console.print(f"-> {target}/table3.json, table3.md, radar_*.png, capability.pt")


@app.command("fingerprints")
def fingerprints_command(
    dataset: DatasetOpt = None,
    run: Annotated[str | None, typer.Option(help="Run whose checkpoints the heat map and t-SNE show.")] = None,
    folds: Annotated[int, typer.Option(help="Cross-validation folds over policies.", min=2)] = 5,
    out: Annotated[Path | None, typer.Option(help="Output folder (default: runs/predictor/fingerprint).")] = None,
    publish: PublishOpt = False,
    json_output: JsonFlag = False,
) -> None:
    """The fingerprint figures and the fingerprint-only MLP that regresses each policy's success rate (MAE)."""
    from alignadv.predictor.jobs import run_fingerprint_study

    target = _out_dir(out, publish, "fingerprint")
    doc = run_fingerprint_study(_dataset_dir(dataset), target, folds=folds, trajectory_run=run)
    doc["out"] = str(target)
    if json_output:
        print_json(doc)
        return
    err_console.print(
        f"{doc['policies']} policies, {folds}-fold MAE {doc['mae']:.4f} (predicting the mean: "
        f"{doc['mae_predict_mean']:.4f}) -> {target}/fingerprint_*.png, fingerprint.json"
    )


@app.command("sweep")
def sweep_command(
    dataset: DatasetOpt = None,
    d_model: Annotated[str, typer.Option(help="Widths to try, comma-separated.")] = "32,64,128",
    dropout: Annotated[str, typer.Option(help="Dropouts to try, comma-separated.")] = "0.1,0.2",
    heads: Annotated[int, typer.Option(help="Attention heads.", min=1)] = 4,
    epochs: Annotated[int, typer.Option(help="Training epochs.", min=1)] = 5,
    split_seed: Annotated[int, typer.Option(help="Seed of the pair split.")] = 0,
    out: Annotated[Path | None, typer.Option(help="Output folder (default: runs/predictor/sweep).")] = None,
    publish: PublishOpt = False,
    json_output: JsonFlag = False,
) -> None:
    """Choose d_model and dropout on the validation pairs (the test pairs stay untouched)."""
    from alignadv.predictor.jobs import run_sweep
    from alignadv.predictor.train import TrainConfig

    try:
        widths, drops = [int(x) for x in d_model.split(",")], [float(x) for x in dropout.split(",")]
    except ValueError:
        raise DatasetError("--d-model takes integers and --dropout numbers, separated by commas") from None
    folder = _dataset_dir(dataset)
    dim = 2 * json.loads((folder / "dataset.json").read_text()).get("probe_m", 149)
    target = _out_dir(out, publish, "sweep")
    log = None if json_output else (lambda line: err_console.print(line, highlight=False))
    doc = run_sweep(folder, target, d_models=widths, dropouts=drops, heads=heads, tc=TrainConfig(epochs=epochs),
                    split_seed=split_seed, fingerprint_dim=dim, log=log)  # fmt: skip
    doc["out"] = str(target)
    if json_output:
        print_json(doc)
        return
    c = doc["chosen"]
    err_console.print(
        f"chosen: d_model {c['d_model']}, dropout {c['dropout']} (val AUC {c['val_auc']:.4f}) -> {target}"
    )
