"""A known field as a torch model d(x, y): the exact polygon geodesic or the Euclidean
distance, for measuring what a loss says about a field whose answer is known
(experiments/paper/bellman_backup.py, the Bellman term's tests)."""

from __future__ import annotations

import numpy as np
import torch

from cspace_geodesic.reference.exact_polygon import ExactPolygonReference


class FixedField(torch.nn.Module):
    """d(x, y) = the exact geodesic to ``reference``'s goal (0 outside the domain, where only a
    step through the boundary reaches; y is ignored) or, without a reference, ‖x − y‖."""

    def __init__(self, reference: ExactPolygonReference | None) -> None:
        super().__init__()
        self.reference = reference

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """x, y: [N, dim] -> [N] (float32)."""
        if self.reference is None:
            return torch.linalg.vector_norm(x - y, dim=1)
        points = x.double().numpy()
        inside = self.reference.domain.contains(points)
        out = np.zeros(len(points))
        out[inside] = self.reference(points[inside])[0]
        return torch.as_tensor(out, dtype=torch.float32)
