"""Privileged experts and batched solvability verdicts (paper §4.2, appendix "Rule-based expert policy").

`evaluate(scenarios, candidates) -> Verdicts [B, K]` rolls the experts out in the batched simulator
on every (scenario, adversarial candidate) pair: I_col (collision), I_rc (clipped route
completion), min TTC and I_solvable = (no collision) ∧ (RC ≥ η_rc = 0.85). The rule expert
(`rule.RuleExpert`) is the paper's π_expert: privileged agent futures over H, own future on the
kinematic bicycle, v_dyn = 75th percentile of nearby vehicle speeds, an intersection speed limit
from waypoint dot products, red-light stops, oriented-box threat tests classified into emergency
brake / evasive acceleration, and decoupled PID control inverted into [steer, throttle] ∈ [−1, 1]².
The search expert (`search.search_runner`, beyond the paper) rolls out a library of motion plans;
the ensemble verdict is solvable when ANY expert solves the pair.

Every constant, with unit and reason, is a field of `config.ExpertConfig` (its docstrings) and is
tabulated in docs/expert.md, with the measured rates and speeds. Nothing here trains or writes files.

    from alignadv.expert.evaluate import evaluate, run_rule_expert, Verdicts
    from alignadv.expert.rule import RuleExpert            # a simulator Policy bound to one batch
    from alignadv.expert.context import ExpertContext      # its privileged per-batch context
    from alignadv.expert.candidates import perturbed_candidates
"""
