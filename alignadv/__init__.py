"""AlignADV: solvable adversarial scenarios and capability-aligned curricula for driving policies.

Importing the package is cheap and has no side effects: no I/O, no connection, no registration,
and no heavy dependency (gymnasium, torch, ray, mlflow) is imported until a module that needs it
is (tests/unit/test_import_weight.py checks it). The gymnasium environment `AlignADV-Scenario-v0`
is registered by `import alignadv.envs_registration` (or its `register_envs()`).
"""

__version__ = "0.1.0"
