"""The paper's loss terms: Eikonal, Soner boundary condition, and sparse data regression."""

from __future__ import annotations

import torch


def eikonal_loss(grad: torch.Tensor) -> torch.Tensor:
    """mean (‖∇d‖ − 1)² over interior points; grad: [N, dim]."""
    return ((torch.linalg.vector_norm(grad, dim=1) - 1.0) ** 2).mean()


def soner_loss(grad: torch.Tensor, normal: torch.Tensor) -> torch.Tensor:
    """mean ReLU(∇d · n) over boundary points, n the inward unit normal; both [N, dim]."""
    return torch.relu((grad * normal).sum(dim=1)).mean()


def data_loss(dist: torch.Tensor, grad: torch.Tensor, dist_gt: torch.Tensor,
              grad_gt: torch.Tensor) -> torch.Tensor:
    """mean ‖d − d_gt‖² + ‖∇d − ∇d_gt‖²; dist [N], grad [N, dim]."""
    return ((dist - dist_gt) ** 2 + ((grad - grad_gt) ** 2).sum(dim=1)).mean()
