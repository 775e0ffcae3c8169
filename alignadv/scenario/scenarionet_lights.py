"""ScenarioNet `dynamic_map_states` -> traffic-light arrays (layouts A and B/C of FORMAT.md).

Layout A stores string states and a top-level `lane` / `stop_point`; B/C store Waymo int codes and
per-frame `lane` / `stop_point`, of which the most common non-zero lane and its first stop point
are used. Values are read through the bounded helpers of `limits.py` and the state table is sized
against `ImportLimits` before it is built. Errors are `ScenarioFormatError` naming the file; this
module never opens files.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import ScenarioFormatError
from alignadv.scenario.limits import ImportLimits, check_alloc, numeric_array, text
from alignadv.scenario.scenarionet_map import as_points
from alignadv.scenario.types import LightState

LIGHT_STATE_CODES: dict[str | None, LightState] = {
    **{f"LANE_STATE_{s.name}": s for s in LightState},
    None: LightState.UNKNOWN,
    "TRAFFIC_LIGHT_UNKNOWN": LightState.UNKNOWN,
    "TRAFFIC_LIGHT_RED": LightState.STOP,
    "TRAFFIC_LIGHT_YELLOW": LightState.CAUTION,
    "TRAFFIC_LIGHT_GREEN": LightState.GO,
}


_MAX_LIGHT_CODE = int(max(LightState))


def _light_codes(raw: Any, frames: int, path: str, lid: str) -> NDArray[np.int8]:
    """Per-frame light states (strings, None or Waymo int codes) as int8[T] LightState codes."""
    if raw is not None and not isinstance(raw, list | tuple | np.ndarray):
        raise ScenarioFormatError(path, f"traffic light {lid}: object_state is {type(raw).__name__}, not a list")
    count = 0 if raw is None else len(raw)
    if count != frames:
        raise ScenarioFormatError(path, f"traffic light {lid}: {count} states for {frames} frames")
    values = list(raw) if raw is not None else []
    try:
        codes = [
            v if isinstance(v, int) else LIGHT_STATE_CODES[v] if v is None or isinstance(v, str) else int(v)
            for v in values
        ]
    except KeyError as exc:
        raise ScenarioFormatError(path, f"traffic light {lid}: unknown state {str(exc.args[0])[:80]!r}") from None
    except (TypeError, ValueError, OverflowError) as exc:
        raise ScenarioFormatError(path, f"traffic light {lid}: state is not a code or name ({exc})") from exc
    out = np.asarray(codes, dtype=np.int64)
    if out.size and (out.min() < 0 or out.max() > _MAX_LIGHT_CODE):
        raise ScenarioFormatError(path, f"traffic light {lid}: state code outside the Waymo enum 0..{_MAX_LIGHT_CODE}")
    return out.astype(np.int8)


def _light_lane_and_stop(
    light: Mapping[str, Any], frames: int, path: str, lid: str, limits: ImportLimits
) -> tuple[str | None, Any]:
    """(controlled lane id or None, stop point) for layout A (top level) or B/C (per frame)."""
    if "lane" in light:
        stop = light.get("stop_point")
        return text(light["lane"], f"traffic light {lid}: lane", path), stop if stop is not None else ()
    state = light.get("state", {})
    if not isinstance(state, Mapping):
        raise ScenarioFormatError(path, f"traffic light {lid}: state is not a dict")
    where = f"traffic light {lid}: state"
    lanes = numeric_array(state.get("lane", np.zeros(frames)), np.int64, f"{where} lane", path, limits).reshape(-1)
    nonzero = lanes[lanes != 0]
    if not nonzero.size:
        return None, ()
    lane = Counter(nonzero.tolist()).most_common(1)[0][0]
    raw_stops = state.get("stop_point", np.zeros((frames, 3)))
    stops = numeric_array(raw_stops, np.float64, f"{where} stop_point", path, limits).reshape(len(lanes), -1)
    return str(lane), stops[int(np.argmax(lanes == lane))]


def parse_lights(
    states: Any, frames: int, lane_index: dict[str, int], path: str, limits: ImportLimits
) -> dict[str, Any]:
    if states is not None and not isinstance(states, Mapping):
        raise ScenarioFormatError(path, f"dynamic_map_states is {type(states).__name__}, not a dict")
    states = states or {}
    check_alloc(path, "traffic-light states", (len(states), frames), 8, limits)
    ids, lanes, stops, codes = [], [], [], []
    missing = 0
    for key, light in states.items():
        lid = text(key, "traffic light id", path)
        if not isinstance(light, Mapping):
            raise ScenarioFormatError(path, f"traffic light {lid}: not a dict")
        lane, stop = _light_lane_and_stop(light, frames, path, lid, limits)
        stop_xy = as_points(stop, f"traffic light {lid} stop_point", path, limits)
        ids.append(lid)
        lanes.append(lane_index.get(lane, -1) if lane is not None else -1)
        missing += lanes[-1] < 0
        stops.append(stop_xy[0] if len(stop_xy) else np.zeros(2))
        state = light.get("state", {})
        codes.append(_light_codes(state.get("object_state") if isinstance(state, Mapping) else None, frames, path, lid))
    return {
        "light_ids": tuple(ids),
        "light_lane": np.asarray(lanes, dtype=np.int32),
        "light_stop": np.asarray(stops, dtype=np.float64).reshape(-1, 2),
        "light_state": np.asarray(codes, dtype=np.int8).reshape(-1, frames),
        "lights_without_lane": missing,
    }
