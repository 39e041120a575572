"""The paper's network: the symmetric factorised distance
d(x, y) = ‖x−y‖(1 + ½(f([x,y]) + f([y,x]))), and its ∇ₓd in closed form given τ and ∇ₓτ
(``soner_from_tau``, what field/closed_form.py's training step uses).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F


class ResMLP(nn.Module):
    """f(z) = SoftPlus(ResMLP_GELU(z)): ``layers`` hidden layers of ``width`` units.

    The first hidden layer projects the input to ``width``; each further hidden layer is a
    residual block h ← h + GELU(W h + b); a linear head gives one value, passed through SoftPlus.
    """

    def __init__(self, in_dim: int, width: int = 128, layers: int = 5) -> None:
        super().__init__()
        if layers < 1 or width < 1:
            raise ValueError(f"ResMLP needs layers >= 1 and width >= 1, got {layers}, {width}")
        self.input = nn.Linear(in_dim, width)
        self.hidden = nn.ModuleList(nn.Linear(width, width) for _ in range(layers - 1))
        self.head = nn.Linear(width, 1)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """z: [N, in_dim] -> [N] (positive)."""
        h = F.gelu(self.input(z))
        for layer in self.hidden:
            h = h + F.gelu(layer(h))
        return F.softplus(self.head(h)).squeeze(-1)


class GeodesicModel(nn.Module):
    """Learned geodesic distance between points of a domain with the given bounds.

    Inputs are mapped to [-1, 1] by the bounds inside the model (so a checkpoint is
    self-contained); the Euclidean factor ‖x − y‖ stays in domain units.
    """

    def __init__(self, bounds: np.ndarray, width: int = 128, layers: int = 5) -> None:
        super().__init__()
        bounds = np.asarray(bounds, dtype=np.float64)
        if bounds.ndim != 2 or bounds.shape[0] != 2 or np.any(bounds[1] <= bounds[0]):
            raise ValueError(f"bounds must be [2, dim] with upper > lower, got {bounds.tolist()}")
        self.dim = bounds.shape[1]
        self.width, self.layers = width, layers
        self.register_buffer("center", torch.tensor(bounds.mean(axis=0), dtype=torch.float32))
        self.register_buffer("half_extent",
                             torch.tensor((bounds[1] - bounds[0]) / 2, dtype=torch.float32))
        self.f = ResMLP(2 * self.dim, width, layers)

    def symmetric_f(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """½(f([x̂, ŷ]) + f([ŷ, x̂])) on bound-normalised inputs; x, y: [N, dim] -> [N]."""
        xn = (x - self.center) / self.half_extent
        yn = (y - self.center) / self.half_extent
        both = self.f(torch.cat([torch.cat([xn, yn], 1), torch.cat([yn, xn], 1)], 0))
        f_xy, f_yx = both.chunk(2)
        return 0.5 * (f_xy + f_yx)

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """d(x, y) for x, y: [N, dim] -> [N]."""
        return torch.linalg.vector_norm(x - y, dim=1) * (1 + self.symmetric_f(x, y))

    def distance_and_gradient(self, x: torch.Tensor, y: torch.Tensor,
                              create_graph: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """d(x, y) [N] and ∇_x d [N, dim]; ``create_graph`` keeps the graph for training."""
        with torch.enable_grad():
            x = x.detach().requires_grad_(True)
            d = self(x, y)
            (g,) = torch.autograd.grad(d.sum(), x, create_graph=create_graph)
        return d, g


def unit_offset(x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """‖x − y‖ [N] and (x − y)/‖x − y‖ [N, dim] (0 where x = y, as autograd's subgradient)."""
    diff = x - y
    r = torch.linalg.vector_norm(diff, dim=1)
    return r, diff / torch.where(r > 0, r, torch.ones_like(r))[:, None]


def soner_from_tau(x: torch.Tensor, y: torch.Tensor, tau: torch.Tensor, grad_tau: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """``GeodesicModel``'s d = ‖x − y‖(1 + τ) [N] and ∇ₓd = (1 + τ)(x − y)/‖x − y‖ + ‖x − y‖∇ₓτ
    [N, dim], from τ [N] and ∇ₓτ [N, dim]."""
    r, unit = unit_offset(x, y)
    factor = 1.0 + tau
    return r * factor, unit * factor[:, None] + r[:, None] * grad_tau
