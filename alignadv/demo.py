"""`make demo`: a short end-to-end look at the system on this machine.

Today (foundation stage) it imports the real ScenarioNet scenarios (or, when that folder is absent,
says so and synthesises a small default set instead), writes them as a dataset, prints the summary
table and renders every scenario to PNG (and a few to GIF) under `runs/demo/`, then lets the recorded
fine-tuned adversarial generator (`results/generation/finetuned/`) perturb the first `--generate`
scenarios that have an adversary candidate: K = 32 candidates judged by the experts, CAT's choice, one PNG
each under `runs/demo/generate/`. Then it runs a short closed loop through the real services (`alignadv up`:
redis-server, MLflow, evaluator workers, the generator and predictor servers, the coordinator and the RLlib TD3
learner, on a small synthesised training set: the real files are never trained on) and prints its summary:
episodes, variants generated / evicted, weight versions, crash rate, RC, and where the MLflow store is.
Run: `python -m alignadv.demo [--gifs N] [--generate N] [--closed-loop-steps N (0: skip)]`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rich.console import Console

from alignadv.errors import AlignADVError
from alignadv.scenario.dataset import write_dataset
from alignadv.scenario.types import Scenario
from alignadv.settings import get_settings, resolve_path

console = Console(stderr=True)


def _load_scenarios(synth_n: int) -> tuple[list[Scenario], str]:
    settings = get_settings()
    real = settings.real_data_dir()
    if real is not None:
        from alignadv.scenario.scenarionet import import_scenarionet

        result = import_scenarionet(real)
        for path, reason in result.refused:
            console.print(f"[yellow]refused[/] {path}: {reason}")
        return list(result.scenarios), f"real ScenarioNet scenarios from {real}"
    console.print(
        f"[yellow]Real ScenarioNet data not found at {settings.scenarionet_dir}[/] "
        "(set ALIGNADV_SCENARIONET_DIR to use yours); using synthesised scenarios instead."
    )
    from alignadv.scenario.synth.generate import synthesize

    return list(synthesize(synth_n, seed=0)), f"{synth_n} synthesised scenarios (seed 0)"


GENERATOR = Path(__file__).resolve().parents[1] / "results" / "generation" / "finetuned" / "finetuned.pt"
"""The recorded fine-tuned generator (committed; `alignadv generator finetune --publish` re-records it)."""


def _generate(scenarios: list[Scenario], out_dir: Path, n: int) -> list[dict[str, object]]:
    """Solvable variants of the first n scenarios with an adversary candidate, one PNG each."""
    if n <= 0:
        return []
    if not GENERATOR.is_file():
        console.print(f"[yellow]No recorded generator at {GENERATOR}[/]: the generation step is skipped.")
        return []
    from alignadv.generator.features import adversary_of
    from alignadv.generator.generate import generate, logged_prior
    from alignadv.generator.render import render_generation
    from alignadv.generator.train import load_model

    model = load_model(GENERATOR)
    usable = [s for s in scenarios if adversary_of(s, model.fcfg) is not None][:n]
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for s, g in zip(usable, generate(usable, model, "solvable"), strict=True):
        png, _ = render_generation(s, g, logged_prior(s, model.fcfg.future), out_dir / f"{s.id}.png")
        solvable = 0 if g.verdicts is None else int(g.verdicts.solvable.sum())
        rows.append({"id": s.id, "png": png, "solvable": solvable, "kept_base": g.kept_base})
    return rows


def _closed_loop(out_dir: Path, steps: int, every: int) -> dict[str, object] | None:
    """A short closed loop through the real services (module docstring); None when skipped."""
    if steps <= 0:
        return None
    import shutil

    from alignadv.cli.launcher import Options, Stack, summary

    if out_dir.exists():
        shutil.rmtree(out_dir)  # the demo's own folder: a fresh library and MLflow store every time
    opts = Options(run_dir=out_dir, evaluators=2, steps=steps, every=every, t_max=max(steps * 0.6, 1.0))
    # a short warm-up, no evaluation but the first, and 8 training bases (variants fill their capacity of 5)
    opts.overrides = ("td3.warmup_steps=500", "td3.eval_every_steps=100000", "env.synth_n=10")
    stack = Stack(opts)
    console.print(f"[bold]Closed loop[/]: {steps} env steps, re-weighting every {every}; logs in {stack.logs}")
    try:
        stack.start(note=lambda line: console.print(f"  {line}"))
        learner = stack.children[-1]
        last = -1
        while learner.alive:
            failed = stack.failed()
            if failed:
                raise AlignADVError(f"{failed[0].name} died: {failed[0].tail()} (log: {failed[0].log})")
            status = stack.library_status()
            if status.get("env_steps", 0) // 500 != last:
                last = int(status.get("env_steps", 0)) // 500
                console.print(f"  env steps {status.get('env_steps', 0):>6}  library {status.get('library_size', 0)}  "
                              f"weights v{status.get('weight_version', 0)}  episodes {status.get('episodes', 0)}  "
                              f"variants played {status.get('variants_played', 0)}")  # fmt: skip
            time.sleep(1.0)
        if learner.proc is not None and learner.proc.returncode != 0:
            raise AlignADVError(f"the learner exited with code {learner.proc.returncode}: {learner.tail()}")
        return summary(stack)
    finally:
        stack.stop()


def run(out_dir: Path, gifs: int, synth_n: int, generations: int = 3, loop_steps: int = 3000,
        loop_every: int = 800) -> dict[str, object]:  # fmt: skip
    from alignadv.cli.data_summary import print_summary
    from alignadv.scenario.render import render_gif, render_scenario

    started = time.perf_counter()
    scenarios, used = _load_scenarios(synth_n)
    console.print(f"[bold]Using[/] {used}")
    dataset = out_dir / "dataset"
    write_dataset(dataset, scenarios, name="demo", report={"source": used}, overwrite=True)
    print_summary(dataset)
    render_dir = out_dir / "render"
    render_dir.mkdir(parents=True, exist_ok=True)
    pngs = [render_scenario(s, render_dir / f"{s.id}.png") for s in scenarios]
    gif_paths = [render_gif(s, render_dir / f"{s.id}.gif") for s in scenarios[:gifs]]
    generated = _generate(scenarios, out_dir / "generate", generations)
    loop = _closed_loop(out_dir / "closed_loop", loop_steps, loop_every)
    return {
        "closed_loop": loop,
        "used": used,
        "dataset": dataset,
        "pngs": pngs,
        "gifs": gif_paths,
        "generated": generated,
        "seconds": round(time.perf_counter() - started, 1),
    }


def _fmt(x: object) -> str:
    return f"{x:.2f}" if isinstance(x, float) else str(x)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: <runs_dir>/demo)")
    parser.add_argument("--gifs", type=int, default=3, help="how many scenarios to animate (default 3)")
    parser.add_argument("--synth-n", type=int, default=12, help="synthesised scenarios when real data is absent")
    parser.add_argument("--generate", type=int, default=3, help="scenarios to perturb with the generator (default 3)")
    parser.add_argument("--closed-loop-steps", type=int, default=3000, help="learner env steps (0: no closed loop)")
    parser.add_argument("--closed-loop-every", type=int, default=800, help="N_eval: env steps per re-weighting")
    args = parser.parse_args(argv)
    out_dir = args.out or resolve_path(get_settings().runs_dir) / "demo"
    try:
        report = run(out_dir, args.gifs, args.synth_n, args.generate, args.closed_loop_steps, args.closed_loop_every)
    except AlignADVError as exc:
        console.print(f"[red]error:[/] {exc}")
        return exc.exit_code
    console.rule("[bold green]AlignADV demo done")
    console.print(f"data used:      {report['used']}")
    console.print(f"dataset:        {report['dataset']}")
    console.print(f"renders (PNG):  {len(report['pngs'])} in {out_dir / 'render'}")  # type: ignore[arg-type]
    console.print(f"animations:     {', '.join(str(p) for p in report['gifs'])}")  # type: ignore[attr-defined]
    for row in report["generated"]:  # type: ignore[attr-defined]
        what = "base kept (no solvable candidate)" if row["kept_base"] else f"{row['solvable']}/32 candidates solvable"
        console.print(f"generated:      {row['png']}  ({what})")
    loop = report["closed_loop"]
    if isinstance(loop, dict):
        console.print(
            f"closed loop:    {loop['env_steps']} env steps, {loop['episodes']} episodes "
            f"({loop['episodes_adversarial']} on adversarial variants), crash rate {_fmt(loop['crash_rate'])}, "
            f"RC {_fmt(loop['route_completion'])}"
        )
        console.print(f"                variants generated {loop['variants_generated']}, evicted "
                      f"{loop['variants_evicted']}, weight versions {loop['weight_versions']}")  # fmt: skip
        store = out_dir / "closed_loop" / "mlflow"
        console.print(f"MLflow:         make mlflow-ui MLFLOW_STORE={store}  (the closed loop's runs at "
                      "http://127.0.0.1:5000; the server of the run itself has stopped)")  # fmt: skip
    console.print("MLflow:         make mlflow-ui  (the runs' store runs/mlruns at http://127.0.0.1:5000)")
    console.print(f"took {report['seconds']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
