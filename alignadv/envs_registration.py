"""Register the gymnasium environments (`register_envs`); `alignadv/__init__.py` calls it on import.

`AlignADV-Scenario-v0`: `entry_point` is the single environment (`AlignADVScenarioEnv`) and
`vector_entry_point` the native batched one (`AlignADVVectorEnv`), so
`gymnasium.make("AlignADV-Scenario-v0")` and
`gymnasium.make_vec("AlignADV-Scenario-v0", num_envs=B, vectorization_mode="vector_entry_point")`
both work. Registration only records import strings: nothing is imported or built until `make`.
"""

from __future__ import annotations

ENV_ID = "AlignADV-Scenario-v0"
ENTRY_POINT = "alignadv.sim.envs:AlignADVScenarioEnv"
VECTOR_ENTRY_POINT = "alignadv.sim.envs:AlignADVVectorEnv"


def register_envs() -> None:
    """Register `AlignADV-Scenario-v0` with gymnasium (idempotent)."""
    import gymnasium

    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT)
