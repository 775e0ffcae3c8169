"""Fast simulator rows for (scenario, candidate) pairs: preprocess the base once, swap in each adversary.

`ScenarioBatch.from_scenarios(scenarios, variants)` rebuilds the reference line, map segments and
grids for every variant; K candidates of one scenario share all of that, and differ only in one
agent's track. `candidate_rows` builds the base `RowData` once (through the simulator's own
`build_row`, cached) and writes each variant's frames into a copy of the agent arrays exactly as
`apply_variant` does (replaced frames valid; frames past the log dropped), so the batch equals
`from_scenarios` on the applied variants (tested). It must never change simulation semantics.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from alignadv.errors import ScenarioValidationError
from alignadv.scenario.types import AdversarialVariant, Scenario
from alignadv.sim.batch import RowCache, RowData, ScenarioBatch, StartSpec, build_row


def base_row(s: Scenario, start: StartSpec = "first", cache: RowCache | None = None) -> RowData:
    """The unperturbed row of `s` (cached under the same key as `ScenarioBatch.from_scenarios`)."""
    key = (s.id, None, start, 15.0, True)
    row = cache.get(key) if cache is not None else None
    if row is None:
        row = build_row(s, start)
        if cache is not None:
            cache.put(key, row)
    return row


def candidate_row(s: Scenario, base: RowData, v: AdversarialVariant | None) -> RowData:
    """`base` (the row of `s`) with variant `v` applied to its adversary's frames (None: `base` itself)."""
    if v is None:
        return base
    slot, used = _slot(s, base.agent_index, v)
    span = slice(v.start_index, v.start_index + used)
    xy, heading, vel, valid = (
        np.array(getattr(base, k)) for k in ("agent_xy", "agent_heading", "agent_vel", "agent_valid")
    )
    xy[span, slot], heading[span, slot], vel[span, slot] = v.position[:used], v.heading[:used], v.velocity[:used]
    valid[span, slot] = True
    return dataclasses.replace(base, id=v.id, agent_xy=xy, agent_heading=heading, agent_vel=vel, agent_valid=valid)


def candidate_rows(
    scenarios: Sequence[Scenario],
    candidates: Sequence[Sequence[AdversarialVariant | None]],
    start: StartSpec = "first",
    cache: RowCache | None = None,
) -> list[RowData]:
    """Rows in (scenario, candidate) order, row i·K + k = scenarios[i] with candidates[i][k]."""
    out: list[RowData] = []
    for s, cands in zip(scenarios, candidates, strict=True):
        base = base_row(s, start, cache)
        out.extend(candidate_row(s, base, v) for v in cands)
    return out


def candidate_batch(
    scenarios: Sequence[Scenario],
    candidates: Sequence[Sequence[AdversarialVariant | None]],
    start: StartSpec = "first",
    cache: RowCache | None = None,
) -> ScenarioBatch:
    """The batch of `candidate_rows` built without a per-candidate copy: the B base rows are padded once,
    repeated K_i times (`ScenarioBatch.take`), and every variant's frames are scattered into its row at once.

    For simulation only: lane centres and painted lines (observation inputs) are left out (`_step_only`).
    """
    base = _step_only(ScenarioBatch.from_rows([base_row(s, start, cache) for s in scenarios]))
    counts = [len(c) for c in candidates]
    batch = base.take(np.repeat(np.arange(len(scenarios)), counts))
    rr: list[np.ndarray] = []
    ff: list[np.ndarray] = []
    ss: list[np.ndarray] = []
    xy: list[np.ndarray] = []
    hd: list[np.ndarray] = []
    vl: list[np.ndarray] = []
    ids = list(batch.ids)
    r = 0
    for i, (s, cands) in enumerate(zip(scenarios, candidates, strict=True)):
        for v in cands:
            if v is not None:
                slot, used = _slot(s, base.agent_index[i], v)
                rr.append(np.full(used, r))
                ff.append(np.arange(v.start_index, v.start_index + used))
                ss.append(np.full(used, slot))
                xy.append(v.position[:used])
                hd.append(v.heading[:used])
                vl.append(v.velocity[:used])
                ids[r] = v.id
            r += 1
    values = {f.name: getattr(batch, f.name) for f in dataclasses.fields(batch)}
    if rr:
        idx = (np.concatenate(rr), np.concatenate(ff), np.concatenate(ss))
        for name, data in (("agent_xy", xy), ("agent_heading", hd), ("agent_vel", vl), ("agent_valid", None)):
            arr = values[name]
            arr.setflags(write=True)  # `take` made a fresh copy that only this function holds
            arr[idx] = True if data is None else np.concatenate(data)
            values[name] = arr
        values["agent_valid_count"] = values["agent_valid"].sum(axis=1, dtype=np.int32)
    values["ids"] = tuple(ids)
    return ScenarioBatch(**values)


def _step_only(batch: ScenarioBatch) -> ScenarioBatch:
    """`batch` without the map segments the simulator step never reads (lane centres and painted lines: the
    observation's; the step tests the precomputed `boundary`), trimmed to one masked-out slot so K copies stay small."""
    keep = {name: getattr(batch, name)[:, :1] for name in ("lanes", "lane_id", "lines", "line_type")}
    masks = {name: np.zeros_like(getattr(batch, name)[:, :1]) for name in ("lane_mask", "line_mask")}
    return dataclasses.replace(batch, **keep, **masks)


def _slot(s: Scenario, agent_index: np.ndarray, v: AdversarialVariant) -> tuple[int, int]:
    """(batch agent slot of v's adversary, frames of v that fit the log), validated as `apply_variant`."""
    if v.base_id != s.id:
        raise ScenarioValidationError("variant.base_id", f"'{v.base_id}' is not base '{s.id}'")
    try:
        idx = s.agents.ids.index(v.adversary_id)
    except ValueError:
        raise ScenarioValidationError("variant.adversary_id", f"no agent '{v.adversary_id}' in '{s.id}'") from None
    slots = np.flatnonzero(agent_index == idx)
    if idx == s.sdc_index or not len(slots):
        raise ScenarioValidationError(
            "variant.adversary_id", f"'{v.adversary_id}' is not a background agent of '{s.id}'"
        )
    if v.start_index >= s.num_frames:
        raise ScenarioValidationError("variant.start_index", f"{v.start_index} past the log end {s.num_frames}")
    return int(slots[0]), min(s.num_frames, v.start_index + v.num_frames) - v.start_index
