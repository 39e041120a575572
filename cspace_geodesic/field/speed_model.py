"""The NTField speed-model baseline: a travel-time field whose boundary is encoded by the speed.

T(x1, x2) = log(τθ(x1, x2))² ‖x1 − x2‖ with τθ = ½(f([x1, x2]) + f([x2, x1])), f the same
SoftPlus ResMLP as the Soner field, trained on ‖∇T‖ = 1 / S*(x) with the speed target

    S*(x) = s_const / d_max · clip(dist(x, obstacles), d_min, d_max)

(the "Neural Eikonal Methods in Robotics" section of the paper; NTFields). Slow near obstacles,
so T grows there: the field "squishes" toward the boundary instead of meeting it exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.model import GeodesicModel, unit_offset


class SpeedModel(GeodesicModel):
    """NTField travel time T(x, y) between points of a domain with the given bounds.

    Shares the body, the input normalisation and ``distance_and_gradient`` of
    ``GeodesicModel``; only the factorisation differs.
    """

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """T(x, y) for x, y: [N, dim] -> [N]."""
        tau = self.symmetric_f(x, y)
        return torch.log(tau) ** 2 * torch.linalg.vector_norm(x - y, dim=1)


def speed_from_tau(x: torch.Tensor, y: torch.Tensor, tau: torch.Tensor, grad_tau: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """``SpeedModel``'s T = log(τ)²‖x − y‖ [N] and
    ∇ₓT = log(τ)²(x − y)/‖x − y‖ + 2 log(τ)/τ ‖x − y‖∇ₓτ [N, dim], from τ [N] and ∇ₓτ [N, dim]."""
    r, unit = unit_offset(x, y)
    log_tau = torch.log(tau)
    return log_tau ** 2 * r, unit * (log_tau ** 2)[:, None] + \
        (2.0 * log_tau / tau * r)[:, None] * grad_tau


@dataclass(frozen=True)
class SpeedTarget:
    """S*(c) = s_const / d_max · clip(c, d_min, d_max) for obstacle distances c."""

    s_const: float = 1.0
    d_min: float = 0.1
    d_max: float = 0.2

    def __post_init__(self) -> None:
        if not (self.s_const > 0 and 0 < self.d_min < self.d_max):
            raise InputError(f"speed model needs s_const > 0 and 0 < d_min < d_max, got "
                             f"s_const={self.s_const}, d_min={self.d_min}, d_max={self.d_max}")

    def __call__(self, clearance: np.ndarray) -> np.ndarray:
        """Speed [N] from obstacle distances [N] (inf allowed: far from everything)."""
        c = np.clip(np.asarray(clearance, dtype=np.float64), self.d_min, self.d_max)
        return self.s_const / self.d_max * c


def speed_eikonal_loss(grad: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
    """mean (S ‖∇T‖ − 1)²: the Eikonal residual ‖∇T‖ = 1/S scaled by S (the plain Eikonal
    loss where S = 1). grad: [N, dim], speed: [N]."""
    return ((speed * torch.linalg.vector_norm(grad, dim=1) - 1.0) ** 2).mean()
