"""Register the gymnasium environments: `import alignadv.envs_registration` (or `register_envs()`).

`AlignADV-Scenario-v0`: `entry_point` is the single environment (`AlignADVScenarioEnv`) and
`vector_entry_point` the native batched one (`AlignADVVectorEnv`), so after the import
`gymnasium.make("AlignADV-Scenario-v0")` and
`gymnasium.make_vec("AlignADV-Scenario-v0", num_envs=B, vectorization_mode="vector_entry_point")`
both work; gymnasium's module syntax `gymnasium.make("alignadv.envs_registration:AlignADV-Scenario-v0")`
does the import itself. Registration is this module's one purpose, so it happens on import (and is
idempotent); it records import strings only: the simulator is imported and built on `make`.

Registration is kept out of `import alignadv` so that importing the package (or
`alignadv.scenario`) never imports gymnasium; gymnasium 1.x has no entry-point plugin hook that
could register lazily instead.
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


register_envs()
