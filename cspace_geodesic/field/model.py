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


class FourierEncoding(nn.Module):
    """e(x̂) = [x̂, sin(2π x̂ B), cos(2π x̂ B)] of a bound-normalised point x̂ [N, dim]: the point
    and ``features`` random Fourier features, B [dim, features] ~ N(0, scale²) drawn once (from
    torch's generator: ``seeded_model`` seeds it) and kept as a buffer, so a checkpoint carries
    it. Lets the ResMLP represent distances that change fast across thin walls (its spectral
    bias smooths them otherwise); ``scale`` is in cycles per unit of x̂ (the domain spans 2)."""

    def __init__(self, dim: int, features: int, scale: float) -> None:
        super().__init__()
        self.features = features
        self.register_buffer("frequencies", 2 * np.pi * scale * torch.randn(dim, features))
        self.out_dim = dim + 2 * features

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """z [N, dim] -> e(z) [N, dim + 2·features]."""
        p = z @ self.frequencies.to(z.dtype)
        return torch.cat([z, torch.sin(p), torch.cos(p)], 1)

    def vjp(self, z: torch.Tensor, grad_e: torch.Tensor) -> torch.Tensor:
        """(∂e/∂z)ᵀ grad_e [N, dim] for z [N, dim] and grad_e [N, dim + 2·features]."""
        w = self.frequencies.to(z.dtype)
        p, dim, m = z @ w, z.shape[1], self.features
        mixed = grad_e[:, dim:dim + m] * torch.cos(p) - grad_e[:, dim + m:] * torch.sin(p)
        return grad_e[:, :dim] + mixed @ w.t()


class GeodesicModel(nn.Module):
    """Learned geodesic distance between points of a domain with the given bounds.

    Inputs are mapped to [-1, 1] by the bounds inside the model (so a checkpoint is
    self-contained), then, with ``features`` > 0, through a ``FourierEncoding``; the Euclidean
    factor ‖x − y‖ stays in domain units.
    """

    def __init__(self, bounds: np.ndarray, width: int = 128, layers: int = 5,
                 features: int = 0, scale: float = 2.0) -> None:
        super().__init__()
        bounds = np.asarray(bounds, dtype=np.float64)
        if bounds.ndim != 2 or bounds.shape[0] != 2 or np.any(bounds[1] <= bounds[0]):
            raise ValueError(f"bounds must be [2, dim] with upper > lower, got {bounds.tolist()}")
        if features < 0 or not scale > 0:
            raise ValueError(f"Fourier features must be >= 0 with scale > 0, got {features}, "
                             f"{scale}")
        self.dim = bounds.shape[1]
        self.width, self.layers = width, layers
        self.register_buffer("center", torch.tensor(bounds.mean(axis=0), dtype=torch.float32))
        self.register_buffer("half_extent",
                             torch.tensor((bounds[1] - bounds[0]) / 2, dtype=torch.float32))
        self.encoding = FourierEncoding(self.dim, features, scale) if features else None
        width_in = self.dim if self.encoding is None else self.encoding.out_dim
        self.f = ResMLP(2 * width_in, width, layers)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """The network's input for points x [N, dim]: x̂ = (x − centre) / half extent, through
        the Fourier encoding when there is one -> [N, dim or dim + 2·features]."""
        xn = (x - self.center) / self.half_extent
        return xn if self.encoding is None else self.encoding(xn)

    def symmetric_f(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """½(f([e(x), e(y)]) + f([e(y), e(x)])) on the encoded inputs; x, y: [N, dim] -> [N]."""
        xn, yn = self.encode(x), self.encode(y)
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
