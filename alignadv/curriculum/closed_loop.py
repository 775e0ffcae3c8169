"""The learner's side of Algorithm 1 (phase 2): which scenario each episode plays, and what flows back.

`ClosedLoopSampler` is the vector env's reset hook (`sim.sampler.ScenarioSampler`) over a `ScenarioLibrary`:

1. draw a scenario of Φ̃_t (bases and variants of the split) by the configured curriculum sampler
   (uniform / static / history / capability; ids and weights re-read at most every `refresh_s`);
2. the trigger g_t = 1{u > ρ_t} (t = the learner's env steps as published in the library); when it fires, a
   generation request for the drawn scenario's base goes to `request_variant` (asynchronous: a bounded pool of
   in-flight requests, never in the env's step loop) and the episode plays the newest variant that finished
   generating (one-draw lookahead: the draws are i.i.d., so a variant of the previous triggered draw stands
   for one of this draw); with none ready it plays the drawn scenario unperturbed and counts a miss;
3. every finished episode writes back, from a writer thread: its `Outcome`, the ego trajectory into the base's
   ego prior (CAT's last 5), and its rollout context (`context.episode_context`).

Every substitution is counted (library counters: triggers, variants_played, generation_misses, queue_full,
generation_errors, no_variant, row_conflicts, writes_dropped, episodes). `request_variant(base_id)` returns the
stored variant's id, or None when no candidate was allowed; it may raise (a generator that is down), which is
counted, never fatal. Nothing here imports a service library: the learner service passes the HTTP client.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from alignadv.curriculum.context import episode_context
from alignadv.curriculum.library import LibraryError, Outcome, ScenarioLibrary
from alignadv.curriculum.samplers import make_curriculum_sampler
from alignadv.curriculum.trigger import TriggerSchedule
from alignadv.scenario.types import AdversarialVariant
from alignadv.sim.sampler import EpisodeRecord, SamplerError, ScenarioSampler

log = logging.getLogger(__name__)

SUCCESS_RC = 0.85
"""An episode succeeds when it does not crash and completes at least this share of its route (paper §5)."""


@dataclass(frozen=True)
class ClosedLoopConfig:
    """What the learner's sampler does (module docstring)."""

    split: str = "train"
    sampler: str = "capability"
    trigger: TriggerSchedule = field(default_factory=TriggerSchedule)
    in_flight: int = 2
    """Generation requests running at once (the bounded queue); a trigger beyond it counts `queue_full`."""
    ready: int = 8
    """Finished variants waiting to be played (oldest dropped beyond it)."""
    refresh_s: float = 1.0
    write_queue: int = 1024
    contexts: bool = True


class ClosedLoopSampler(ScenarioSampler):
    """The learner's reset hook over the scenario library (module docstring)."""

    wants_rollouts = True

    def __init__(
        self,
        library: ScenarioLibrary,
        config: ClosedLoopConfig | None = None,
        request_variant: Callable[[str], str | None] | None = None,
    ) -> None:
        super().__init__()
        self.library, self.cfg = library, config or ClosedLoopConfig()
        self.request_variant = request_variant
        self._curriculum = make_curriculum_sampler(self.cfg.sampler, library, self.cfg.split)
        self._ids: tuple[str, ...] = ()
        self._p: NDArray[np.float64] | None = None
        self._refreshed = -np.inf
        self._env_steps = 0
        self._variants: dict[str, AdversarialVariant] = {}
        self._pinned: dict[str, tuple[AdversarialVariant, int]] = {}  # handed out, episode not written: never pruned
        self._ready: deque[AdversarialVariant] = deque()
        self._flying: set[Future[None]] = set()
        self._lock = threading.Lock()
        self._counts: Counter[str] = Counter()
        self._counts_lock = threading.Lock()
        self._warned: dict[str, float] = {}
        self._pool = ThreadPoolExecutor(max_workers=max(1, self.cfg.in_flight), thread_name_prefix="alignadv-gen")
        self._writes: queue.Queue[Sequence[EpisodeRecord] | None] = queue.Queue(maxsize=self.cfg.write_queue)
        self._writer = threading.Thread(target=self._write_loop, name="alignadv-library-writer", daemon=True)
        self._writer.start()

    # what the env can play -------------------------------------------------------------------
    def _refresh(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._refreshed < self.cfg.refresh_s and self._p is not None:
            return
        pool = set(self.ids)
        ids = []
        for sid in self.library.ids(self.cfg.split):
            if sid in pool or sid in self._variants:
                ids.append(sid)
            elif pool:
                item = self._fetch_variant(sid)
                if item is not None and item.base_id in pool:
                    ids.append(sid)
        live = set(ids)
        with self._lock:
            for sid in [k for k in self._variants if k not in live]:
                del self._variants[sid]  # evicted from the library
        if not ids:
            raise SamplerError(f"split '{self.cfg.split}' of the library holds none of this env's scenarios")
        self._ids = tuple(ids)
        self._p = self._curriculum.probabilities(self._ids)
        self._env_steps = self.library.env_steps()
        self._refreshed = now

    def _fetch_variant(self, sid: str) -> AdversarialVariant | None:
        try:
            item = self.library.scenario(sid)
        except LibraryError:
            return None  # evicted meanwhile
        if isinstance(item, AdversarialVariant):
            with self._lock:
                self._variants[sid] = item
            return item
        return None

    def variant_of(self, scenario_id: str) -> AdversarialVariant | None:
        pinned = self._pinned.get(scenario_id)
        if pinned is not None:
            return pinned[0]
        v = self._variants.get(scenario_id)
        return v if v is not None else self._fetch_variant(scenario_id)

    def _pin(self, v: AdversarialVariant) -> None:
        """Keep `v` known until its episode is written (the library may evict it while it is played)."""
        with self._lock:
            held = self._pinned.get(v.id)
            self._pinned[v.id] = (v, (held[1] if held else 0) + 1)

    def _unpin(self, scenario_id: str) -> None:
        with self._lock:
            held = self._pinned.get(scenario_id)
            if held is not None:
                if held[1] <= 1:
                    del self._pinned[scenario_id]
                else:
                    self._pinned[scenario_id] = (held[0], held[1] - 1)

    # drawing ---------------------------------------------------------------------------------
    def sample(self, n: int, rng: np.random.Generator, env_index: NDArray[np.int64] | None = None) -> list[str]:
        self._refresh()
        assert self._p is not None
        drawn = [self._ids[i] for i in rng.choice(len(self._ids), size=n, p=self._p)]
        out = []
        for sid in drawn:
            v = self.variant_of(sid) if sid not in self.ids else None
            play: AdversarialVariant | str = v if v is not None else sid
            if self.cfg.trigger.fires(self._env_steps, float(rng.random())):
                self._inc("triggers")
                self._submit(v.base_id if v is not None else sid)
                with self._lock:
                    ready = self._ready.popleft() if self._ready else None
                if ready is None:
                    self._inc("generation_misses")
                else:
                    self._inc("variants_played")
                    play = ready
            if isinstance(play, AdversarialVariant):
                self._pin(play)
                out.append(play.id)
            else:
                out.append(play)
        return out

    def _submit(self, base_id: str) -> None:
        if self.request_variant is None:
            return
        with self._lock:
            self._flying = {f for f in self._flying if not f.done()}
            if len(self._flying) >= self.cfg.in_flight:
                self._inc("queue_full")
                return
            self._inc("generation_requests")
            self._flying.add(self._pool.submit(self._generate, base_id))

    def _generate(self, base_id: str) -> None:
        assert self.request_variant is not None
        try:
            vid = self.request_variant(base_id)
        except Exception as exc:  # a generator that is down or refuses: counted, the learner goes on
            self._inc("generation_errors")
            self._warn("generation", f"generation for {base_id} failed: {exc}")
            return
        if vid is None:
            self._inc("no_variant")
            return
        v = self._fetch_variant(vid)
        if v is None:
            self._inc("generation_lost")
            return
        with self._lock:
            self._ready.append(v)
            while len(self._ready) > self.cfg.ready:
                self._ready.popleft()
                self._inc("ready_dropped")

    def _warn(self, kind: str, message: str, every_s: float = 10.0) -> None:
        """Log a failure of `kind` at most once per `every_s` (the counters hold how many there were)."""
        now = time.monotonic()
        if now - self._warned.get(kind, -np.inf) >= every_s:
            self._warned[kind] = now
            log.warning("%s", message)

    def _inc(self, name: str, by: int = 1) -> None:
        with self._counts_lock:
            self._counts[name] += by

    def played(self, wanted: str, actual: str) -> None:
        self._inc("row_conflicts")
        self._unpin(wanted)
        v = self.variant_of(actual) if actual not in self.ids else None
        if v is not None:
            self._pin(v)

    # writing back ----------------------------------------------------------------------------
    def episodes_ended(self, episodes: Sequence[EpisodeRecord]) -> None:
        try:
            self._writes.put_nowait(list(episodes))
        except queue.Full:
            self._inc("writes_dropped", len(episodes))

    def _write_loop(self) -> None:
        last_flush = time.monotonic()
        while True:
            try:
                batch = self._writes.get(timeout=0.5)
            except queue.Empty:
                batch = []
            if batch is None:
                self._flush_counts()
                return
            for rec in batch:
                self._write(rec)
            if time.monotonic() - last_flush > 1.0:
                self._flush_counts()
                last_flush = time.monotonic()

    def _write(self, rec: EpisodeRecord) -> None:
        m = rec.metrics
        crash, rc = bool(m.get("crash", False)), float(m.get("route_completion", 0.0))
        outcome = Outcome(crash=crash, route_completion=rc, success=(not crash) and rc >= SUCCESS_RC,
                          cost=float(m.get("cost", 0.0)), env_steps=self._env_steps)  # fmt: skip
        try:
            self.library.record_outcome(rec.scenario_id, outcome)
            self.library.push_ego_trajectory(rec.base_id, np.concatenate([rec.ego_xy, rec.ego_heading[:, None]], 1))
            if self.cfg.contexts:
                self.library.set_context(rec.scenario_id, episode_context(rec))
            self._inc("episodes")
            self._inc("episodes_adversarial", int(rec.scenario_id != rec.base_id))
            self._inc("crashes", int(crash))
        except LibraryError as exc:  # evicted while it was played, or the library is unreachable: counted
            self._inc("writes_failed")
            self._warn("write", f"could not write the outcome of {rec.scenario_id}: {exc}")
        finally:
            self._unpin(rec.scenario_id)

    def _flush_counts(self) -> None:
        with self._counts_lock:
            counts, self._counts = self._counts, Counter()
        try:
            for name, value in counts.items():
                if value:
                    self.library.count(name, value)
        except LibraryError as exc:
            with self._counts_lock:
                self._counts.update(counts)  # keep them for the next flush
            log.warning("could not flush counters: %s", exc)

    def close(self, timeout_s: float = 10.0) -> None:
        """Finish the queued writes, flush the counters, stop the threads."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._writes.put(None)
        self._writer.join(timeout_s)
