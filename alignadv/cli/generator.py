"""`alignadv generator pretrain|finetune|evaluate` and `alignadv generate`: the adversarial generator (paper §4.2).

`generator pretrain` trains the forecaster (winner-takes-all, resumable) on the training split plus extra
synthesised scenarios and reports it against the constant-velocity and lane-following baselines on the test
split and the real files; `generator finetune` builds the expert-labelled preference pairs and runs DPO
against the frozen pretrained model (resumable, best epoch by held-out solvable rate); `generator evaluate`
writes the paper's Table 2 (all K candidates of every scenario) for both models on train / test / real.
Every job writes only its run dir under `runs/generator/` (and an MLflow run, `--no-track` to skip);
`--publish` copies the kept model and its reports to `results/generation/...`.

`generate SCENARIO_OR_DATASET` perturbs scenarios: `--mode replay|vanilla|solvable`, `--against BUNDLE`
(the ego prior is the policy's own rollout), `--gif` (all K candidates coloured by verdict, the ego prior,
the chosen one), `--export-scenarionet DIR` (the chosen variants as ScenarioNet pickles MetaDrive replays).
Bad input is one line and a non-zero exit (`GenerationError`, `DatasetError`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from alignadv.cli.common import err_console, notice, print_json
from alignadv.errors import DatasetError, GenerationError, RunDirError
from alignadv.settings import get_settings, resolve_path

app = typer.Typer(
    help="The adversarial generator: pretrain, DPO fine-tune, evaluate (paper §4.2).", no_args_is_help=True
)

RESULTS = Path("results/generation")
PRETRAINED = RESULTS / "pretrained" / "best.pt"
FINETUNED = RESULTS / "finetuned" / "finetuned.pt"
EXPERIMENT = "alignadv-generator"

JsonFlag = Annotated[bool, typer.Option("--json", help="Print exactly one JSON document.")]
Resume = Annotated[bool, typer.Option("--resume", help="Continue the run in --run-dir from its checkpoint.")]
Publish = Annotated[bool, typer.Option("--publish", help="Copy the kept model and reports to results/generation/.")]
Track = Annotated[bool, typer.Option("--track/--no-track", help="Log the job as an MLflow run.")]


def register(parent: typer.Typer) -> None:
    """Add `generator ...` and `generate` to the `alignadv` app."""
    parent.add_typer(app, name="generator")
    parent.command("generate")(generate_command)


def _runs(*parts: str) -> Path:
    return resolve_path(get_settings().runs_dir).joinpath(*parts)


def _check_run_dir(run: Path, resume: bool, marker: str) -> None:
    if (run / marker).exists() and not resume:
        raise RunDirError(f"{run} already holds a run: pass --resume to continue it or --run-dir for a new one")
    if resume and not (run / marker).exists():
        notice(f"{run} has no checkpoint yet: starting fresh")


class _Logger:
    """Per-epoch records to stderr and (optionally) MLflow."""

    def __init__(self, run: Path, name: str, params: dict[str, Any], track: bool, json_output: bool) -> None:
        self.tracker = None
        self.json_output = json_output
        if track:
            from alignadv.rl.mlflow_tracking import Tracker

            self.tracker = Tracker(
                run, experiment=EXPERIMENT, run_name=name, params=params, runs_dir=resolve_path(get_settings().runs_dir)
            )

    def __call__(self, record: dict[str, Any]) -> None:
        if self.tracker is not None:
            self.tracker.log_metrics({k.replace("@", "_at_"): v for k, v in record.items()}, int(record["epoch"]))
        if not self.json_output:
            shown = ", ".join(f"{k} {v:.4g}" for k, v in record.items() if isinstance(v, float))
            err_console.print(f"epoch {record['epoch']}: {shown}", highlight=False)

    def finish(self, artifacts: list[Path]) -> None:
        if self.tracker is not None:
            for path in artifacts:
                if path.exists():
                    self.tracker.log_artifact(path)
            self.tracker.finish()


def _finish_job(run: Path, doc: dict[str, Any], names: list[str], log: _Logger, publish_to: Path | None,
                json_output: bool) -> bool:  # fmt: skip
    """The end of a training job: its files to MLflow, published if asked, the JSON document printed.
    Returns whether the caller should still print its human summary (not with --json)."""
    from alignadv.generator.jobs import publish_model

    log.finish([run / n for n in names])
    if publish_to is not None:
        doc["published"] = [str(p) for p in publish_model(run, publish_to, names)]
    doc["run_dir"] = str(run)
    if json_output:
        print_json(doc)
    return not json_output


@app.command("pretrain")
def pretrain_command(
    run_dir: Annotated[
        Path | None, typer.Option("--run-dir", help="Run folder (default runs/generator/pretrain).")
    ] = None,
    epochs: Annotated[int, typer.Option("--epochs", min=1, help="Training epochs.")] = 30,
    extra: Annotated[int, typer.Option("--extra", min=0, help="Extra synthesised scenarios (seeds 1000+).")] = 1200,
    val: Annotated[int, typer.Option("--val", min=1, help="Validation scenarios (seeds 5000+), best epoch.")] = 100,
    batch_size: Annotated[int, typer.Option("--batch-size", min=1)] = 128,
    tiny: Annotated[bool, typer.Option("--tiny", help="A small model (smoke runs and tests).")] = False,
    resume: Resume = False,
    publish: Publish = False,
    track: Track = True,
    json_output: JsonFlag = False,
) -> None:
    """Pretrain the forecaster; report minADE/minFDE/miss rate at K = 1/6/32 against both baselines."""
    from dataclasses import asdict

    from alignadv.generator.config import ModelConfig, TrainConfig
    from alignadv.generator.jobs import run_pretrain, tiny_config

    run = run_dir or _runs("generator", "pretrain")
    _check_run_dir(run, resume, "checkpoint.pt")
    tc = TrainConfig(epochs=epochs, batch_size=batch_size)
    mc = tiny_config() if tiny else ModelConfig()
    log = _Logger(run, "pretrain", {"extra": extra, "val": val, **asdict(tc), **asdict(mc)}, track, json_output)
    doc = run_pretrain(run, extra=extra, val=val, train_config=tc, model_config=mc, resume=resume, log=log)
    names = ["best.pt", "pretrain_report.json", "history.json", "pretraining.png"]
    if _finish_job(run, doc, names, log, RESULTS / "pretrained" if publish else None, json_output):
        _print_forecasting(doc["forecasting"])


def _print_forecasting(report: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title="forecasting (minADE / minFDE m, miss rate)", title_justify="left", header_style="bold")
    for col in ("set", "K", "model", "lane following", "constant velocity"):
        table.add_column(col)
    for name, doc in report.items():
        for k in doc["model"]:
            cells = [doc[m][k] for m in ("model", "lane_following", "constant_velocity")]
            table.add_row(
                name, str(k), *[f"{c['minADE']:.2f} / {c['minFDE']:.2f}, {c['miss_rate']:.3f}" for c in cells]
            )
    err_console.print(table)


@app.command("finetune")
def finetune_command(
    reference: Annotated[
        Path, typer.Option("--reference", help="Pretrained model (the frozen reference).")
    ] = PRETRAINED,
    run_dir: Annotated[
        Path | None, typer.Option("--run-dir", help="Run folder (default runs/generator/finetune).")
    ] = None,
    epochs: Annotated[int, typer.Option("--epochs", min=1, help="DPO epochs (one step per scenario).")] = 30,
    lr: Annotated[float, typer.Option("--lr", help="AdamW learning rate (SAGE: 1e-5).")] = 1e-5,
    beta: Annotated[float, typer.Option("--beta", help="DPO temperature (paper: 0.05).")] = 0.05,
    k: Annotated[int, typer.Option("--k", min=2, help="Candidates per scenario.")] = 32,
    heldout: Annotated[int, typer.Option("--heldout", min=1, help="Held-out scenarios (seeds 5000+).")] = 60,
    resume: Resume = False,
    publish: Publish = False,
    track: Track = True,
    json_output: JsonFlag = False,
) -> None:
    """Fine-tune the generator with DPO on expert-labelled preference pairs of the training split."""
    from alignadv.generator.jobs import run_finetune

    if not reference.is_file():
        raise GenerationError(f"{reference}: no such model file (run 'alignadv generator pretrain --publish')")
    run = run_dir or _runs("generator", "finetune")
    _check_run_dir(run, resume, "checkpoint.pt")
    params = {"reference": str(reference), "epochs": epochs, "lr": lr, "beta": beta, "k": k, "heldout": heldout}
    log = _Logger(run, "finetune", params, track, json_output)
    doc = run_finetune(reference, run, epochs=epochs, lr=lr, beta=beta, k=k, heldout=heldout, resume=resume, log=log)
    names = ["finetuned.pt", "finetune_report.json", "history.json", "dpo_dynamics.png"]
    if not _finish_job(run, doc, names, log, RESULTS / "finetuned" if publish else None, json_output):
        return
    err_console.print(f"preference data: {doc['preferences']}", highlight=False)
    err_console.print(
        f"best epoch {doc['best']['epoch']}: held-out solvable rate "
        f"{doc['best'].get('heldout/solvable_rate', float('nan')):.4f}; wrote {run}",
        highlight=False,
    )


@app.command("evaluate")
def evaluate_command(
    pretrained: Annotated[Path, typer.Option("--pretrained", help="The pretrained model.")] = PRETRAINED,
    finetuned: Annotated[
        Path | None, typer.Option("--finetuned", help="The fine-tuned model (default: recorded).")
    ] = None,
    sets: Annotated[str, typer.Option("--sets", help="Comma-separated: train, test, real.")] = "train,test,real",
    k: Annotated[int, typer.Option("--k", min=2, help="Candidates per scenario.")] = 32,
    policy: Annotated[Path | None, typer.Option("--policy", help="Policy bundle for the attack strength.")] = Path(
        "results/experts/e1/bundle"
    ),
    limit: Annotated[int | None, typer.Option("--limit", min=1, help="First N scenarios of each set.")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Report folder (default runs/generator/evaluate).")] = None,
    publish: Annotated[bool, typer.Option("--publish", help="Write to results/generation/ instead.")] = False,
    json_output: JsonFlag = False,
) -> None:
    """The paper's Table 2 over all K candidates (unsolvable, solvable rate, min TTC, APD, FPD, variance)."""
    from alignadv.generator.jobs import run_evaluate

    names = [s.strip() for s in sets.split(",") if s.strip()]
    bad = sorted(set(names) - {"train", "test", "real"})
    if bad or not names:
        raise typer.BadParameter(
            f"unknown set(s) {', '.join(bad) or '(none)'}: use train, test, real", param_hint="--sets"
        )
    models = {"pretrained": pretrained}
    fine = finetuned if finetuned is not None else (FINETUNED if FINETUNED.is_file() else None)
    if fine is not None:
        models["finetuned"] = fine
    for path in models.values():
        if not path.is_file():
            raise GenerationError(f"{path}: no such model file")
    bundle = None
    if policy is not None:
        from alignadv.rl.bundle import PolicyBundle

        bundle = PolicyBundle.load(policy)
    target = RESULTS if publish else (out or _runs("generator", "evaluate"))
    say = (lambda m: None) if json_output else (lambda m: err_console.print(m, highlight=False))
    doc = run_evaluate(models, target, sets=names, k=k, policy=bundle, limit=limit, log=say)
    doc["out"] = str(target)
    if json_output:
        print_json(doc)
        return
    err_console.print((Path(target) / "table2.md").read_text(), highlight=False, markup=False)


@app.command("gallery")
def gallery_command(
    pretrained: Annotated[Path, typer.Option("--pretrained", help="The pretrained model.")] = PRETRAINED,
    finetuned: Annotated[Path, typer.Option("--finetuned", help="The fine-tuned model.")] = FINETUNED,
    split: Annotated[str, typer.Option("--split", help="Split of the default set: train or test.")] = "test",
    n: Annotated[int, typer.Option("--n", min=1, help="Cases to draw.")] = 4,
    out: Annotated[Path | None, typer.Option("--out", help="Folder (default runs/generator/gallery).")] = None,
    publish: Annotated[bool, typer.Option("--publish", help="Write to results/generation/gallery/ instead.")] = False,
    json_output: JsonFlag = False,
) -> None:
    """Before / after pictures: the pretrained model's unsolvable vanilla choice next to the fine-tuned choice."""
    from alignadv.generator.jobs import run_gallery

    if split not in {"train", "test"}:
        raise typer.BadParameter(f"unknown split '{split}': use train or test", param_hint="--split")
    for path in (pretrained, finetuned):
        if not path.is_file():
            raise GenerationError(f"{path}: no such model file")
    target = RESULTS / "gallery" if publish else (out or _runs("generator", "gallery"))
    cases = run_gallery(pretrained, finetuned, target, split=split, n=n)
    if json_output:
        print_json({"out": str(target), "cases": cases})
        return
    for case in cases:
        err_console.print(f"{case['base_id']}: {target / case['png']}", highlight=False)
    if not cases:
        err_console.print(f"no case on the {split} split: every vanilla choice is solvable", highlight=False)


def _load(path: Path, scenario_id: str | None, split: str | None) -> list[Any]:
    from alignadv.cli.expert import load_scenarios

    scenarios = load_scenarios(path, split)
    if scenario_id is not None:
        found = [s for s in scenarios if s.id == scenario_id]
        if not found:
            raise DatasetError(f"{path}: no scenario with id '{scenario_id}'")
        scenarios = found
    return scenarios


def generate_command(
    source: Annotated[
        Path,
        typer.Argument(
            metavar="SCENARIO_OR_DATASET", help="A scenario file, a dataset folder or a folder of ScenarioNet .pkl."
        ),
    ],
    scenario_id: Annotated[str | None, typer.Option("--id", help="Only this scenario of a dataset.")] = None,
    split: Annotated[str | None, typer.Option("--split", help="Only this split of a dataset.")] = None,
    limit: Annotated[int | None, typer.Option("--limit", min=1, help="First N scenarios.")] = None,
    mode: Annotated[
        str, typer.Option("--mode", help="replay | vanilla (pretrained) | solvable (fine-tuned).")
    ] = "solvable",
    model: Annotated[Path | None, typer.Option("--model", help="Generator model (default: the recorded one).")] = None,
    k: Annotated[int | None, typer.Option("--k", help="Candidates per scenario (default: the model's K).")] = None,
    against: Annotated[
        Path | None,
        typer.Option("--against", metavar="BUNDLE", help="Attack this policy's own rollout (its ego prior)."),
    ] = None,
    gif: Annotated[bool, typer.Option("--gif", help="Also write a GIF per scenario (PNG always).")] = False,
    export: Annotated[
        Path | None,
        typer.Option("--export-scenarionet", metavar="DIR", help="Write the chosen variants as ScenarioNet pickles."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Pictures + generation.json (default runs/generate).")
    ] = None,
    json_output: JsonFlag = False,
) -> None:
    """Perturb scenarios with the adversarial generator: K candidates, CAT's selection, expert solvability."""
    import json

    import numpy as np

    from alignadv.generator.features import adversary_of
    from alignadv.generator.generate import MODES, generate, logged_prior
    from alignadv.generator.train import load_model
    from alignadv.scenario.folders import inside

    if not source.exists():
        raise DatasetError(f"{source}: no such file or folder")
    if mode not in MODES:
        raise GenerationError(f"unknown mode '{mode}' (modes: {', '.join(MODES)})")
    path = model or (FINETUNED if mode == "solvable" else PRETRAINED)
    if not path.is_file():
        raise GenerationError(
            f"{path}: no such model file (pass --model, or run 'alignadv generator "
            f"{'finetune' if mode == 'solvable' else 'pretrain'} --publish')"
        )
    net = load_model(path)
    k = net.cfg.k if k is None else k
    if not 1 <= k <= net.cfg.raw_modes:
        raise GenerationError(f"K = {k} is out of range (1 ... {net.cfg.raw_modes} raw modes of this model)")
    scenarios = _load(source, scenario_id, split)[:limit]
    usable = [s for s in scenarios if adversary_of(s, net.fcfg) is not None]
    if not usable:
        first = scenarios[0].id if len(scenarios) == 1 else f"none of {len(scenarios)} scenarios"
        raise GenerationError(f"{first}: no adversary candidate with a full 1 s history")
    priors = None
    if against is not None:
        from alignadv.generator.quality import policy_priors
        from alignadv.rl.bundle import PolicyBundle

        priors = policy_priors(PolicyBundle.load(against), usable, net.fcfg.future)
    gens = generate(usable, net, mode, k=k, priors=priors, generator_version=path.stem)
    out_dir = out or _runs("generate")
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for s, g in zip(usable, gens, strict=True):
        row: dict[str, Any] = {"base_id": s.id, "mode": g.mode, "kept_base": g.kept_base, "seconds": g.seconds}
        if g.adversary is not None:
            row["adversary_id"] = s.agents.ids[g.adversary]
        if g.choice is not None:
            row |= {"chosen": g.choice.index, "reason": g.choice.reason}
        if g.variant is not None:
            row |= {"variant_id": g.variant.id, "score": g.variant.score}
        if g.verdicts is not None:
            row["solvable_candidates"] = int(np.sum(g.verdicts.solvable))
        if mode != "replay":
            from alignadv.generator.render import render_generation

            prior = priors[s.id] if priors else logged_prior(s, net.fcfg.future)
            png, gif_path = render_generation(
                s, g, prior, inside(out_dir, f"{s.id}.png"), inside(out_dir, f"{s.id}.gif") if gif else None
            )
            row |= {"png": str(png), "gif": None if gif_path is None else str(gif_path)}
        rows.append(row)
    doc: dict[str, Any] = {
        "model": str(path),
        "mode": mode,
        "k": k,
        "against": None if against is None else str(against),
        "scenarios": len(scenarios),
        "skipped_no_adversary": len(scenarios) - len(usable),
        "kept_base": sum(g.kept_base for g in gens),
        "rows": rows,
    }
    if export is not None:
        from alignadv.scenario.scenarionet_export import export_scenarionet
        from alignadv.scenario.types import apply_variant

        variants = [apply_variant(s, g.variant) for s, g in zip(usable, gens, strict=True) if g.variant is not None]
        if not variants:
            raise GenerationError("no variant to export: every base scenario was kept")
        doc["exported"] = [str(p) for p in export_scenarionet(variants, export, notice=notice)]
    (out_dir / "generation.json").write_text(json.dumps(doc, indent=2, sort_keys=True, default=float) + "\n")
    if json_output:
        print_json(doc)
        return
    for row in rows:
        what = f"chosen #{row['chosen']} ({row['reason']})" if not row["kept_base"] else "base kept"
        err_console.print(f"{row['base_id']}: {what}", highlight=False)
    err_console.print(f"wrote {out_dir / 'generation.json'}", highlight=False)
