"""AlignADV: solvable adversarial scenarios and capability-aligned curricula for driving policies.

Importing the package has no side effects beyond defining names (no I/O, no network).
"""

__version__ = "0.1.0"
