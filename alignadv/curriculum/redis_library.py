"""`ScenarioLibrary` in Redis (DESIGN.md "Redis layout"): what the services share.

Keys, under a prefix (default `alignadv:`; tests use their own so several libraries share one server):

- `scenario:{id}` the base scenario's protobuf bytes (immutable); `bases:{split}` list of base ids in insertion
  order; `split_of` hash id -> split; `all` set of every live id (bases and variants);
- `variants:{base_id}` sorted set of variant ids by creation sequence, `variant:{id}` the variant's bytes (its
  sequence is the sorted-set score); `seq` the sequence counter. Insert + evict-oldest beyond the capacity is one
  Lua script (atomic: no reader sees N_max + 1 variants, an evicted variant's outcomes and context go with it);
- `weights:{version}` one `WeightVersion` message (ids, float64 weights, source, env steps) and `weights:current`
  the version number: a version is one value, written and made current in one script after its ids are
  checked, so `weights()` reads a complete version or none (DESIGN.md sketches a hash per version; one value
  publishes 2,298 ids in 7.8 ms at p50 against 20.1 ms as a hash, in two bench runs, and is just as whole); the
  last `keep_versions` versions are kept;
- `outcomes:{id}` capped list of `Outcome` messages, `context:{id}` an `ArrayMap`, `ego_prior:{base_id}` the
  last 5 ego trajectories (`NDArray` messages);
- `counters` hash of named counts (episodes, fallbacks, ...) and `env_steps` (the learner's step counter).

Decoded base scenarios are cached in the process (they never change). Every error is a one-line LibraryError.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import redis
from numpy.typing import NDArray

from alignadv.curriculum.library import EGO_PRIOR_LENGTH, N_MAX, LibraryError, Outcome, WeightVersion
from alignadv.pb import alignadv_pb2 as pb
from alignadv.scenario.codec import (
    decode_array,
    decode_array_map,
    decode_scenario,
    decode_variant,
    encode_array,
    encode_array_map,
    encode_scenario,
    encode_variant,
)
from alignadv.scenario.types import AdversarialVariant, Scenario

DEFAULT_PREFIX = "alignadv:"
_SCRIPT_IDS = 7000
"""Ids the publish script checks itself (below Lua's unpack limit of 8,000 values)."""

_ADD_BASE = """
local p = ARGV[1]
local id, split = ARGV[2], ARGV[3]
if redis.call('EXISTS', p .. 'variant:' .. id) == 1 then return redis.error_reply('VARIANT') end
local known = redis.call('HGET', p .. 'split_of', id)
if known then
  if known ~= split then return redis.error_reply('SPLIT') end
  return 0
end
redis.call('SET', p .. 'scenario:' .. id, ARGV[4])
redis.call('HSET', p .. 'split_of', id, split)
redis.call('RPUSH', p .. 'bases:' .. split, id)
redis.call('SADD', p .. 'all', id)
return 1
"""

_ADD_VARIANT = """
local p = ARGV[1]
local id, base, cap = ARGV[2], ARGV[3], tonumber(ARGV[5])
if redis.call('HEXISTS', p .. 'split_of', base) == 0 then return redis.error_reply('NOBASE') end
if redis.call('SISMEMBER', p .. 'all', id) == 1 then return redis.error_reply('EXISTS') end
local seq = redis.call('INCR', p .. 'seq')
redis.call('SET', p .. 'variant:' .. id, ARGV[4])
redis.call('ZADD', p .. 'variants:' .. base, seq, id)
redis.call('SADD', p .. 'all', id)
local n = redis.call('ZCARD', p .. 'variants:' .. base)
local evicted = {}
if n > cap then
  evicted = redis.call('ZRANGE', p .. 'variants:' .. base, 0, n - cap - 1)
  for _, old in ipairs(evicted) do
    redis.call('ZREM', p .. 'variants:' .. base, old)
    redis.call('SREM', p .. 'all', old)
    redis.call('DEL', p .. 'variant:' .. old, p .. 'outcomes:' .. old, p .. 'context:' .. old)
  end
end
return {seq, evicted}
"""

_IDS = """
local p = ARGV[1]
local out = {}
for _, b in ipairs(redis.call('LRANGE', p .. 'bases:' .. ARGV[2], 0, -1)) do
  out[#out + 1] = b
  for _, v in ipairs(redis.call('ZRANGE', p .. 'variants:' .. b, 0, -1)) do out[#out + 1] = v end
end
return out
"""

_PUBLISH = """
local p = ARGV[1]
if #ARGV > 3 then
  local found = redis.call('SMISMEMBER', p .. 'all', unpack(ARGV, 4))
  for i = 1, #found do
    if found[i] == 0 then return redis.error_reply('UNKNOWN ' .. ARGV[3 + i]) end
  end
end
local v = redis.call('INCR', p .. 'weights:seq')
redis.call('SET', p .. 'weights:' .. v, ARGV[2])
redis.call('SET', p .. 'weights:current', v)
local keep = tonumber(ARGV[3])
if v - keep >= 1 then redis.call('DEL', p .. 'weights:' .. (v - keep)) end
return v
"""

_PUSH_CAPPED = """
local p = ARGV[1]
if redis.call('SISMEMBER', p .. 'all', ARGV[2]) == 0 then return redis.error_reply('NOSUCH') end
redis.call('RPUSH', KEYS[1], ARGV[3])
redis.call('LTRIM', KEYS[1], -tonumber(ARGV[4]), -1)
return 1
"""

_SET_IF_LIVE = """
if redis.call('SISMEMBER', ARGV[1] .. 'all', ARGV[2]) == 0 then return redis.error_reply('NOSUCH') end
redis.call('SET', KEYS[1], ARGV[3])
return 1
"""


def _outcome_bytes(o: Outcome) -> bytes:
    msg = pb.Outcome(crash=o.crash, route_completion=o.route_completion, success=o.success, cost=o.cost,
                     env_steps=o.env_steps)  # fmt: skip
    return msg.SerializeToString(deterministic=True)


def _outcome_from(data: bytes) -> Outcome:
    m = pb.Outcome.FromString(data)
    return Outcome(m.crash, m.route_completion, m.success, m.cost, m.env_steps)


@dataclass
class RedisLibrary:
    """`ScenarioLibrary` on a Redis server (module docstring). `client` is a `redis.Redis` (bytes replies)."""

    client: redis.Redis
    capacity: int = N_MAX
    prefix: str = DEFAULT_PREFIX
    max_outcomes: int = 100
    keep_versions: int = 8
    _bases_cache: dict[str, Scenario] = field(default_factory=dict, repr=False)
    _scripts: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.capacity < 1:
            raise LibraryError(f"capacity must be >= 1, got {self.capacity}")
        for name, src in (("add_base", _ADD_BASE), ("add_variant", _ADD_VARIANT), ("ids", _IDS),
                          ("publish", _PUBLISH), ("push", _PUSH_CAPPED), ("set", _SET_IF_LIVE)):  # fmt: skip
            self._scripts[name] = self.client.register_script(src)

    @classmethod
    def from_url(cls, url: str, **kwargs: Any) -> RedisLibrary:
        """A library on the server at `url` (`redis://host:port/db`), with timeouts and retry on reconnect."""
        from redis.backoff import ExponentialBackoff
        from redis.retry import Retry

        client = redis.Redis.from_url(
            url, socket_timeout=10, socket_connect_timeout=5, health_check_interval=30,
            retry=Retry(ExponentialBackoff(cap=2.0, base=0.05), 6),
            retry_on_error=[redis.ConnectionError, redis.TimeoutError],
        )  # fmt: skip
        return cls(client, **kwargs)

    def _k(self, *parts: str) -> str:
        return self.prefix + ":".join(parts)

    def _run(self, name: str, args: list[Any], keys: list[str] | None = None) -> Any:
        try:
            return self._scripts[name](keys=keys or [], args=[self.prefix, *args])
        except redis.ResponseError as exc:
            raise LibraryError(self._explain(str(exc), args)) from None
        except redis.RedisError as exc:
            raise LibraryError(f"scenario library (Redis) unavailable: {exc}") from None

    @staticmethod
    def _explain(code: str, args: list[Any]) -> str:
        name = str(args[0]) if args else "?"
        if "VARIANT" in code or "SPLIT" in code:
            return f"{name}: already in the library as another scenario or split"
        if "NOBASE" in code:
            return f"{name}: its base {args[1]} is not in the library"
        if "EXISTS" in code:
            return f"{name}: a scenario with this id is already in the library"
        if "UNKNOWN" in code:
            return f"weights for scenarios not in the library: {code.split('UNKNOWN', 1)[1].strip()}"
        if "NOSUCH" in code:
            return f"{name}: no such scenario in the library"
        return f"scenario library (Redis): {code}"

    def _call(self, fn: Any, *args: Any) -> Any:
        try:
            return fn(*args)
        except redis.RedisError as exc:
            raise LibraryError(f"scenario library (Redis) unavailable: {exc}") from None

    # bases and variants ------------------------------------------------------------------------
    def add_base(self, scenario: Scenario, split: str) -> None:
        self._run("add_base", [scenario.id, split, encode_scenario(scenario)])
        self._bases_cache[scenario.id] = scenario

    def bases(self, split: str) -> tuple[str, ...]:
        return tuple(x.decode() for x in self._call(self.client.lrange, self._k("bases", split), 0, -1))

    def scenario(self, scenario_id: str) -> Scenario | AdversarialVariant:
        if scenario_id in self._bases_cache:
            return self._bases_cache[scenario_id]
        pipe = self.client.pipeline(transaction=False)
        pipe.get(self._k("scenario", scenario_id))
        pipe.get(self._k("variant", scenario_id))
        base_blob, variant_blob = self._call(pipe.execute)
        if base_blob is not None:
            s = decode_scenario(base_blob)
            self._bases_cache[scenario_id] = s
            return s
        if variant_blob is None:
            raise LibraryError(f"{scenario_id}: no such scenario in the library")
        v = decode_variant(variant_blob)
        seq = self._call(self.client.zscore, self._k("variants", v.base_id), scenario_id)
        return v if seq is None else _with_sequence(v, int(seq))

    def add_variant(self, variant: AdversarialVariant) -> tuple[str, ...]:
        _, evicted = self._run(
            "add_variant", [variant.id, variant.base_id, encode_variant(variant), str(self.capacity)]
        )  # fmt: skip
        return tuple(x.decode() for x in evicted)

    def variants(self, base_id: str) -> tuple[str, ...]:
        pipe = self.client.pipeline(transaction=False)
        pipe.hexists(self._k("split_of"), base_id)
        pipe.zrange(self._k("variants", base_id), 0, -1)
        known, ids = self._call(pipe.execute)
        if not known:
            raise LibraryError(f"{base_id}: no such base scenario")
        return tuple(x.decode() for x in ids)

    def variants_many(self, base_ids: tuple[str, ...] | list[str]) -> dict[str, tuple[str, ...]]:
        """The live variant ids of many bases in one round trip (an unknown base has none)."""
        pipe = self.client.pipeline(transaction=False)
        for b in base_ids:
            pipe.zrange(self._k("variants", b), 0, -1)
        rows = self._call(pipe.execute) if base_ids else []
        return {b: tuple(x.decode() for x in r) for b, r in zip(base_ids, rows, strict=True)}

    def ids(self, split: str) -> tuple[str, ...]:
        return tuple(x.decode() for x in self._run("ids", [split]))

    def size(self) -> int:
        """Number of live scenarios (bases and variants) over all splits."""
        return int(self._call(self.client.scard, self._k("all")))

    # weights -----------------------------------------------------------------------------------
    def publish_weights(self, weights: Mapping[str, float], source: str = "", env_steps: int = 0) -> int:
        ids = list(weights)
        w = np.array([float(weights[k]) for k in ids], np.float64)
        bad = np.flatnonzero(~np.isfinite(w) | (w < 0))
        if len(bad):
            raise LibraryError(f"{ids[bad[0]]}: weight {w[bad[0]]} is not finite and >= 0")
        msg = pb.WeightVersion(source=source, env_steps=env_steps, ids=ids)
        msg.weights.CopyFrom(pb.NDArray.FromString(encode_array(w)))
        blob = msg.SerializeToString()
        head, tail = ids[:-_SCRIPT_IDS], ids[-_SCRIPT_IDS:]  # the script checks at most Lua's unpack limit
        for start in range(0, len(head), _SCRIPT_IDS):  # a larger version: check the rest here first
            chunk = head[start : start + _SCRIPT_IDS]
            found = self._call(self.client.smismember, self._k("all"), chunk)
            missing = [sid for sid, ok in zip(chunk, found, strict=True) if not ok]
            if missing:
                raise LibraryError(f"weights for scenarios not in the library: {', '.join(missing[:5])}")
        return int(self._run("publish", [blob, str(self.keep_versions), *tail]))

    def weights(self, version: int | None = None) -> WeightVersion | None:
        """The current weight version (or the kept `version`); None before the first one is published."""
        if version is None:
            current = self._call(self.client.get, self._k("weights", "current"))
            if current is None:
                return None
            version = int(current)
        blob = self._call(self.client.get, self._k("weights", str(version)))
        if blob is None:
            return None
        msg = pb.WeightVersion.FromString(blob)
        w = decode_array(msg.weights.SerializeToString(), "weights")
        return WeightVersion(version, dict(zip(msg.ids, w.tolist(), strict=True)), msg.source, int(msg.env_steps))

    # outcomes, contexts, ego prior -------------------------------------------------------------
    def record_outcome(self, scenario_id: str, outcome: Outcome) -> None:
        self._run("push", [scenario_id, _outcome_bytes(outcome), str(self.max_outcomes)],
                  keys=[self._k("outcomes", scenario_id)])  # fmt: skip

    def outcomes(self, scenario_id: str) -> tuple[Outcome, ...]:
        return tuple(_outcome_from(b) for b in self._call(self.client.lrange, self._k("outcomes", scenario_id), 0, -1))

    def outcomes_many(self, scenario_ids: tuple[str, ...] | list[str]) -> dict[str, tuple[Outcome, ...]]:
        """The outcomes of many scenarios in one round trip (the history predictor over the whole library)."""
        pipe = self.client.pipeline(transaction=False)
        for sid in scenario_ids:
            pipe.lrange(self._k("outcomes", sid), 0, -1)
        rows = self._call(pipe.execute)
        return {sid: tuple(_outcome_from(b) for b in r) for sid, r in zip(scenario_ids, rows, strict=True)}

    def set_context(self, scenario_id: str, context: Mapping[str, NDArray[Any]]) -> None:
        self._run("set", [scenario_id, encode_array_map(dict(context))], keys=[self._k("context", scenario_id)])

    def context(self, scenario_id: str) -> Mapping[str, NDArray[Any]] | None:
        blob = self._call(self.client.get, self._k("context", scenario_id))
        return None if blob is None else decode_array_map(blob)

    def contexts_many(self, scenario_ids: tuple[str, ...] | list[str]) -> dict[str, Mapping[str, NDArray[Any]] | None]:
        """The rollout contexts of many scenarios in one round trip (the capability predictor's inputs)."""
        blobs = self._call(self.client.mget, [self._k("context", sid) for sid in scenario_ids]) if scenario_ids else []
        return {sid: None if b is None else decode_array_map(b) for sid, b in zip(scenario_ids, blobs, strict=True)}

    def push_ego_trajectory(self, base_id: str, trajectory: NDArray[np.float32]) -> None:
        traj = np.asarray(trajectory, np.float32)
        if traj.ndim != 2 or traj.shape[1] < 2:
            raise LibraryError(f"{base_id}: an ego trajectory is float32[T, >= 2], got shape {traj.shape}")
        if not self._call(self.client.hexists, self._k("split_of"), base_id):
            raise LibraryError(f"{base_id}: no such base scenario")
        self._run("push", [base_id, encode_array(traj), str(EGO_PRIOR_LENGTH)], keys=[self._k("ego_prior", base_id)])

    def ego_prior(self, base_id: str) -> tuple[NDArray[np.float32], ...]:
        blobs = self._call(self.client.lrange, self._k("ego_prior", base_id), 0, -1)
        return tuple(decode_array(b, "ego_prior") for b in blobs)

    # counters ----------------------------------------------------------------------------------
    def count(self, name: str, by: int = 1) -> int:
        """Add `by` to the named counter (episodes, generation misses, ...); returns the new value."""
        return int(self._call(self.client.hincrby, self._k("counters"), name, by))

    def counters(self) -> dict[str, int]:
        return {k.decode(): int(v) for k, v in self._call(self.client.hgetall, self._k("counters")).items()}

    def set_env_steps(self, steps: int) -> None:
        """Publish the learner's env-step counter (the coordinator schedules re-weighting by it)."""
        self._call(self.client.set, self._k("env_steps"), int(steps))

    def env_steps(self) -> int:
        v = self._call(self.client.get, self._k("env_steps"))
        return int(v) if v is not None else 0


def _with_sequence(v: AdversarialVariant, seq: int) -> AdversarialVariant:
    from dataclasses import replace

    return replace(v, sequence=seq)
