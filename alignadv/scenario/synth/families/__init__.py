"""Road-family registry: name -> builder `(rng) -> Network` (STYLE habit 3: a new family is one module).

Families: straight multi-lane road, curved road, on-ramp merge, signalised four-way intersection,
T-junction with a stop sign. Builders draw every random parameter from the generator they are given.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from alignadv.scenario.synth.families import curved, intersection, merge, straight, tjunction
from alignadv.scenario.synth.network import Network

Builder = Callable[[np.random.Generator], Network]

FAMILIES: dict[str, Builder] = {
    "straight": straight.build,
    "curved": curved.build,
    "merge": merge.build,
    "intersection": intersection.build,
    "t_junction": tjunction.build,
}
"""Every road family by name (the value of `metadata["road_family"]`)."""
