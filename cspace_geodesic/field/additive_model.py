"""An additive factorisation of the distance, for goals in pockets (issue 15).

The paper's d = ‖x − y‖(1 + τ) makes ∇ₓd = (1 + τ)û + ‖x − y‖∇ₓτ (û = (x − y)/‖x − y‖): near
the goal the radial term dominates, so a descent heads straight at the goal unless
|∇τ| ≥ (1 + τ)/‖x − y‖. A configuration 0.3 rad from a goal but behind a wall, at geodesic
distance 3 rad, needs τ ≈ 9 and |∇τ| ≈ 33 per rad: τ must grow like 1/‖x − y‖ in the sectors
behind the walls and stay near 0 in the open one (experiments/approach_accuracy.py measured
such starts at a field d / L of 0.1–0.3). Here

    d(x, y) = r + s(r)·τ(x, y),   r = ‖x − y‖,   s(r) = 1 − exp(−r / ℓ),

with the same symmetric τ = ½(f([x̂, ŷ]) + f([ŷ, x̂])) ≥ 0 (so d ≥ r, and d(y, y) = 0), and
∇ₓd = (1 + s′(r)τ)û + s(r)∇ₓτ, s′ = exp(−r / ℓ)/ℓ: behind a wall τ ≈ D − r stays bounded and
turning the descent sideways needs |∇τ| of order 1, not 1/r.
"""

from __future__ import annotations

import torch

from cspace_geodesic.field.model import GeodesicModel, unit_offset

ADDITIVE_LENGTH = 0.1
"""ℓ (domain units, rad for robots): within about ℓ of the goal the distance is Euclidean."""


class AdditiveModel(GeodesicModel):
    """d(x, y) = r + (1 − exp(−r/ℓ))·τ(x, y); body and normalisation of ``GeodesicModel``."""

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """d(x, y) for x, y: [N, dim] -> [N]."""
        r = torch.linalg.vector_norm(x - y, dim=1)
        return r + (1.0 - torch.exp(-r / ADDITIVE_LENGTH)) * self.symmetric_f(x, y)


def additive_from_tau(x: torch.Tensor, y: torch.Tensor, tau: torch.Tensor,
                      grad_tau: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``AdditiveModel``'s d [N] and ∇ₓd [N, dim] from τ [N] and ∇ₓτ [N, dim]."""
    r, unit = unit_offset(x, y)
    decay = torch.exp(-r / ADDITIVE_LENGTH)
    s = 1.0 - decay
    radial = 1.0 + decay / ADDITIVE_LENGTH * tau
    return r + s * tau, unit * radial[:, None] + s[:, None] * grad_tau
