"""AlignADV: solvable adversarial scenarios and capability-aligned curricula for driving policies.

Importing the package does no I/O and opens no connection. Its one side effect is registering the
gymnasium environment `AlignADV-Scenario-v0` (string entry points only; nothing is built until
`gymnasium.make`), as the simulator's contract requires.
"""

from alignadv.envs_registration import register_envs as _register_envs

__version__ = "0.1.0"

_register_envs()
