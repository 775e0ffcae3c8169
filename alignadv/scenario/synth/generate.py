"""Procedural naturalistic scenario synthesis: the embedded default data set (DESIGN.md, paper Sec. 5).

`synthesize(n, seed)` builds n scenarios deterministically from the seed: per scenario a road family
(`families/`), its network, a traffic simulation with the SDC as one IDM driver (`traffic.py`, many
scenarios per run via `batch.py`) and the recorded Scenario (`record.py`). A draw that fails a
data-quality check (`quality.py`), loses the SDC, leaves it standing or has no vehicle interacting with
it (no adversary candidate, `stats.interaction_stats`; quiet standing starts) is rejected and redrawn from
the next sub-seed, so every returned scenario passes all checks. Scenario i depends only on (seed, i,
its family): not on n's batching, the batch size or the number of worker processes. No I/O.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from alignadv.errors import SynthesisError
from alignadv.scenario.quality import QualityReport, check_scenario
from alignadv.scenario.stats import InteractionStats, interaction_stats
from alignadv.scenario.synth.agents import CAR, SDC_SPEED_FACTOR, STOP_SIGN_WAIT_S, sample_population, sdc_population
from alignadv.scenario.synth.batch import Job, simulate
from alignadv.scenario.synth.config import SynthConfig
from alignadv.scenario.synth.families import FAMILIES
from alignadv.scenario.synth.families.parking import non_overlapping
from alignadv.scenario.synth.network import Network
from alignadv.scenario.synth.record import build_scenario
from alignadv.scenario.synth.spawn import layout
from alignadv.scenario.synth.tables import compile_network
from alignadv.scenario.synth.traffic import SimLog
from alignadv.scenario.synth.workers import die_with_parent
from alignadv.scenario.types import DT, Scenario

GENERATOR_VERSION = "alignadv-synth-3"
"""Written into every scenario's metadata; bump when the synthesis changes what a seed produces."""


def family_schedule(n: int, weights: dict[str, float], seed: int) -> list[str]:
    """Family of each of n scenarios: counts by largest remainder of the weights, order shuffled by seed."""
    names = sorted(k for k, w in weights.items() if w > 0)
    unknown = sorted(set(weights) - set(FAMILIES))
    if unknown:
        raise SynthesisError(f"unknown road families {unknown} (known: {', '.join(sorted(FAMILIES))})")
    if not names:
        raise SynthesisError("no road family has a positive weight")
    w = np.array([weights[k] for k in names], dtype=np.float64)
    exact = n * w / w.sum()
    counts = np.floor(exact).astype(int)
    counts[np.argsort(-(exact - counts), kind="stable")[: n - counts.sum()]] += 1
    schedule = [name for name, c in zip(names, counts, strict=False) for _ in range(c)]
    order = np.random.default_rng([seed, 0x5EED]).permutation(n)
    return [schedule[i] for i in order]


@dataclass
class Draft:
    """One draw of one scenario: everything before and after its simulation."""

    index: int
    family: str
    attempt: int
    rng: np.random.Generator
    net: Network
    job: Job
    sdc_route: int


def _sdc_start(net: Network, rng: np.random.Generator, limit: np.ndarray) -> tuple[int, float, float]:
    """(route, station m, speed m/s) of the SDC at simulation start, from the family's choices."""
    weights = np.array([c[2] for c in net.sdc_choices])
    route, u, _ = net.sdc_choices[int(rng.choice(len(weights), p=weights / weights.sum()))]
    return int(route), float(u), float(limit[route] * rng.uniform(*net.sdc_speed))


def _release(net: Network, warmup_s: float) -> float:
    """Apply the SDC's release time (`Network.sdc_release_s`, seconds after the first recorded frame):
    its signal group (0) turns green then (the plan's offset). Returns the seconds the SDC stands at a
    stop sign before going (its `stop_hold`: until the release for an SDC standing from the start)."""
    if net.sdc_release_s is None:
        return STOP_SIGN_WAIT_S
    t = warmup_s + net.sdc_release_s  # seconds after the simulation start
    if net.plan is not None:
        plan = net.plan
        cycle = sum(plan.green_s) + len(plan.green_s) * (plan.yellow_s + plan.all_red_s)
        net.plan = replace(plan, offset_s=float(-t % cycle))  # group 0's green begins at tau = 0
    return max(STOP_SIGN_WAIT_S, t)


def prepare(index: int, family: str, attempt: int, cfg: SynthConfig) -> Draft:
    """Network, tables and layout of draw `attempt` of scenario `index` (all its random draws)."""
    rng = np.random.default_rng([cfg.seed, index, attempt, sorted(FAMILIES).index(family)])
    net = FAMILIES[family](rng)
    tab = compile_network(net)
    limit = np.array([net.lanes[r.lanes[0]].speed_limit for r in net.routes])
    sdc = _sdc_start(net, rng, limit)
    duration = (round(cfg.warmup_s / DT) + cfg.frames) * DT
    hold = _release(net, cfg.warmup_s)
    factor = float(rng.uniform(*SDC_SPEED_FACTOR))
    sdc = (sdc[0], sdc[1], min(sdc[2], factor * float(limit[sdc[0]])))
    lay = layout(rng, net, tab, limit, sdc, sdc_population(hold, factor), duration)
    return Draft(index, family, attempt, rng, net, Job(net, tab, lay), sdc[0])


def finish(d: Draft, log: SimLog, cfg: SynthConfig) -> tuple[Scenario, QualityReport]:
    """The recorded Scenario of a simulated draft and its quality report."""
    net, rng = d.net, d.rng
    parked = sample_population(rng, np.full(len(net.parking), CAR, dtype=np.int64))
    size = np.stack([parked.length, parked.width, parked.height], axis=1)
    if net.parking:
        keep = non_overlapping(
            np.array([p for p, _ in net.parking]), np.array([h for _, h in net.parking]), size[:, :2]
        )
        net.parking = [slot for slot, k in zip(net.parking, keep, strict=False) if k]
        size = size[keep]
    meta = {
        "road_family": d.family, "generator": GENERATOR_VERSION, "seed": str(cfg.seed), "index": str(d.index),
        "attempt": str(d.attempt), "sdc_route_movement": net.routes[d.sdc_route].movement,
        **({"sdc_route_via": net.routes[d.sdc_route].via} if net.routes[d.sdc_route].via else {}), **net.metadata,
    }  # fmt: skip
    sid = scenario_id(cfg.seed, d.index, d.family)
    s = build_scenario(sid, net, d.job.tab, d.job.lay, log, size, rng, cfg.history_frames, cfg.sensor_range_m, meta)
    return s, check_scenario(s)


def acceptable(s: Scenario, report: QualityReport, cfg: SynthConfig) -> bool:
    """Keep a draw: all quality checks pass, the SDC is valid throughout and drives min_sdc_path_m."""
    return bool(s.agents.valid[s.sdc_index].all()) and s.route_length() >= cfg.min_sdc_path_m and report.ok


@dataclass(frozen=True)
class Synthesized:
    """A synthesised scenario with its data-quality report and interaction statistics."""

    scenario: Scenario
    quality: QualityReport
    stats: InteractionStats


def _with_interest(s: Scenario, report: QualityReport) -> Synthesized:
    """Flag the most interacting vehicle (the stats' adversary candidate) as the object of interest."""
    stats = interaction_stats(s)
    if stats.adversary_index is None:
        return Synthesized(s, report, stats)
    s = s.replace(objects_of_interest=(stats.adversary_index,))
    return Synthesized(s, report, dataclasses.replace(stats, adversary_from_interest=True))


def synthesize_indices(tasks: list[tuple[int, str]], cfg: SynthConfig) -> list[Synthesized]:
    """Scenarios for (index, family) tasks, simulated cfg.batch_size at a time; rejected draws are
    redrawn (next attempt) in later batches. Raises SynthesisError after cfg.max_attempts."""
    done: dict[int, Synthesized] = {}
    pending = [(i, fam, 0) for i, fam in tasks]
    while pending:
        chunk, pending = pending[: cfg.batch_size], pending[cfg.batch_size :]
        drafts = [prepare(i, fam, a, cfg) for i, fam, a in chunk]
        logs = simulate([d.job for d in drafts], round(cfg.warmup_s / DT), cfg.frames)
        for d, log in zip(drafts, logs, strict=True):
            s, report = finish(d, log, cfg)
            row = _with_interest(s, report) if acceptable(s, report, cfg) else None
            if row is not None and row.stats.adversary_index is not None:  # some vehicle interacts with the SDC
                done[d.index] = row
            elif d.attempt + 1 < cfg.max_attempts:
                pending.append((d.index, d.family, d.attempt + 1))
            else:
                raise SynthesisError(
                    f"scenario {d.index} ({d.family}, seed {cfg.seed}): no valid draw in {cfg.max_attempts} attempts"
                )
    return [done[i] for i, _ in tasks]


def _encoded_chunk(
    args: tuple[list[tuple[int, str]], SynthConfig],
) -> list[tuple[bytes, QualityReport, InteractionStats]]:
    """Worker entry: a chunk as protobuf bytes plus reports (Scenarios themselves are not picklable)."""
    from alignadv.scenario.codec import encode_scenario

    return [(encode_scenario(x.scenario), x.quality, x.stats) for x in synthesize_indices(*args)]


def scenario_id(seed: int, index: int, family: str) -> str:
    """The id of scenario `index` of `seed` (known before synthesis, e.g. for splits)."""
    return f"syn-s{seed}-{index:05d}-{family}"


def iter_synthesize(cfg: SynthConfig, workers: int = 1) -> Iterator[Synthesized]:
    """Yield cfg.n scenarios in index order, using `workers` processes (1 = in this process)."""
    if cfg.n < 1:
        raise SynthesisError(f"n must be >= 1, got {cfg.n}")
    if cfg.batch_size < 1 or cfg.max_attempts < 1:
        raise SynthesisError("batch_size and max_attempts must be >= 1")
    tasks = list(enumerate(family_schedule(cfg.n, dict(cfg.family_weights), cfg.seed)))
    chunks = [tasks[k : k + cfg.batch_size] for k in range(0, len(tasks), cfg.batch_size)]
    if workers <= 1 or len(chunks) == 1:
        for chunk in chunks:
            yield from synthesize_indices(chunk, cfg)
        return
    from alignadv.scenario.codec import decode_scenario

    pool = ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent, initargs=(os.getpid(),))
    try:  # workers end with this process (workers.py); an error, interrupt or early stop ends them too
        for rows in pool.map(_encoded_chunk, [(c, cfg) for c in chunks]):
            yield from (Synthesized(decode_scenario(b), q, st) for b, q, st in rows)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def synthesize(n: int, seed: int = 0, workers: int = 1, **overrides: object) -> list[Scenario]:
    """n scenarios for `seed` (SynthConfig defaults; `overrides` replace fields)."""
    cfg = replace(SynthConfig(), n=n, seed=seed, **overrides)  # type: ignore[arg-type]
    return [x.scenario for x in iter_synthesize(cfg, workers)]
