"""The adversarial trigger schedule (paper §4.4, Algorithm 1): when an episode's scenario is perturbed.

ρ_t = max(ρ_min, 1 − κ · t / T_max · (1 − ρ_min)), and at each episode start g_t = 1{u > ρ_t} with u ~ U(0, 1):
no perturbation at t = 0 (ρ = 1), then linearly more, down to ρ_min at t = T_max / κ, after which a share
1 − ρ_min of the episodes is adversarial. Paper defaults: ρ_min = 0.1, κ = 2, T_max = 1e6 env steps.
"""

from __future__ import annotations

from dataclasses import dataclass

from alignadv.curriculum.library import LibraryError


@dataclass(frozen=True)
class TriggerSchedule:
    """ρ_t and g_t (module docstring); t in env steps."""

    rho_min: float = 0.1
    kappa: float = 2.0
    t_max: float = 1e6

    def __post_init__(self) -> None:
        if not 0.0 <= self.rho_min <= 1.0 or self.kappa < 0 or self.t_max <= 0:
            raise LibraryError(
                f"trigger schedule needs 0 <= rho_min <= 1, kappa >= 0, t_max > 0 (got {self.rho_min}, "
                f"{self.kappa}, {self.t_max})"
            )

    def rho(self, t: float) -> float:
        """ρ_t: the probability that an episode starting at env step t plays its scenario unperturbed."""
        return max(self.rho_min, 1.0 - self.kappa * float(t) / self.t_max * (1.0 - self.rho_min))

    def fires(self, t: float, u: float) -> bool:
        """g_t = 1{u > ρ_t} for a uniform draw u in [0, 1)."""
        return u > self.rho(t)
