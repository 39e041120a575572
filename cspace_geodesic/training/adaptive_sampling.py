"""Residual-based adaptive resampling of interior points (RAR-D; off by default).

Every ``every`` iterations a pool of uniform interior candidates is scored by the Eikonal
residual (‖∇d‖ − 1)² of the current model; a ``fraction`` of each interior batch is then drawn
from the pool with probability ∝ residual^k / mean(residual^k) + c. Spurious sources (local
minima of d away from the goal, e.g. hidden at the boundary where the Soner condition holds)
show up as residual peaks where the smooth network flattens the cone's tip; resampling puts
the Eikonal loss there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from cspace_geodesic.domains.base import Domain
from cspace_geodesic.field.model import GeodesicModel


@dataclass
class ResidualResampler:
    """Keeps a residual-weighted pool of interior points for one goal."""

    domain: Domain
    goal: torch.Tensor
    """Shape [dim], on the model's device."""
    fraction: float
    """Share of each interior batch drawn from the pool."""
    pool_size: int = 4096
    every: int = 100
    k: float = 2.0
    c: float = 0.0
    _pool: np.ndarray | None = field(default=None, repr=False)
    _prob: np.ndarray | None = field(default=None, repr=False)

    def refresh(self, model: GeodesicModel, rng: np.random.Generator) -> None:
        """Score a new candidate pool with the current model."""
        pool = self.domain.sample_interior(self.pool_size, rng)
        x = torch.as_tensor(pool, dtype=torch.float32, device=self.goal.device)
        _, g = model.distance_and_gradient(x, self.goal.expand_as(x))
        res = ((torch.linalg.vector_norm(g, dim=1) - 1) ** 2).detach().cpu().double().numpy()
        w = res ** self.k
        w = w / max(w.mean(), 1e-30) + self.c
        self._pool, self._prob = pool, w / w.sum()

    def sample(self, model: GeodesicModel, n: int, step: int,
               rng: np.random.Generator) -> np.ndarray:
        """n interior points: uniform ones plus residual-weighted ones from the pool, [n, dim]."""
        if self._pool is None or step % self.every == 0:
            self.refresh(model, rng)
        m = int(round(self.fraction * n))
        chosen = self._pool[rng.choice(len(self._pool), size=m, p=self._prob)]
        return np.concatenate([self.domain.sample_interior(n - m, rng), chosen])
