"""The paper's loss terms: Eikonal, Soner boundary condition, and sparse data regression; and
the ``TrainingBatch`` one iteration computes them on."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class TrainingBatch:
    """One iteration's points and targets, float32 tensors on the model's device."""

    points: dict[str, torch.Tensor]
    """Part name -> points [N_i, dim], in this order: 'interior' (Eikonal), 'boundary'
    (Soner), 'data'; a part is absent when it is off or empty."""
    goals: dict[str, torch.Tensor]
    """Part name -> y of d(x, y): one goal [dim], or one per point [N_i, dim] (all pairs)."""
    normals: torch.Tensor | None = None
    """Inward unit normals of the boundary points [N_boundary, dim]."""
    speed: torch.Tensor | None = None
    """S* at the interior then the boundary points [N_interior + N_boundary] (speed model)."""
    data_distance: torch.Tensor | None = None
    """d_gt of the data points [N_data]."""
    data_gradient: torch.Tensor | None = None
    """∇d_gt of the data points [N_data, dim]."""


def eikonal_loss(grad: torch.Tensor) -> torch.Tensor:
    """mean (‖∇d‖ − 1)² over interior points; grad: [N, dim]."""
    return ((torch.linalg.vector_norm(grad, dim=1) - 1.0) ** 2).mean()


def soner_loss(grad: torch.Tensor, normal: torch.Tensor) -> torch.Tensor:
    """mean ReLU(∇d · n) over boundary points, n the inward unit normal; both [N, dim]."""
    return torch.relu((grad * normal).sum(dim=1)).mean()


def data_loss(dist: torch.Tensor, grad: torch.Tensor, dist_gt: torch.Tensor,
              grad_gt: torch.Tensor) -> torch.Tensor:
    """mean ‖d − d_gt‖² + ‖∇d − ∇d_gt‖²; dist [N], grad [N, dim]. A tuple whose ∇d_gt is NaN
    is a distance-only label (data/goal_graph.py): its gradient term is 0."""
    known = torch.isfinite(grad_gt).all(dim=1)
    gradient_term = ((grad - torch.nan_to_num(grad_gt)) ** 2).sum(dim=1)
    return ((dist - dist_gt) ** 2 + torch.where(known, gradient_term, 0.0)).mean()
