"""Accuracy of a field on a fixed evaluation set: the paper's maximum errors and mean errors."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from cspace_geodesic.data.dataset import Reference
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.field.field import Field

EVAL_SEED = 20_240_601
"""Evaluation points never depend on a training seed."""


@dataclass(frozen=True)
class EvaluationSet:
    """Fixed interior points with ground truth, and boundary points with inward normals."""

    interior: np.ndarray
    """Shape [N, dim]."""
    distance: np.ndarray
    """Shape [N]."""
    gradient: np.ndarray
    """Shape [N, dim]."""
    boundary: np.ndarray
    """Shape [M, dim]."""
    normal: np.ndarray
    """Shape [M, dim]."""


@dataclass(frozen=True)
class Metrics:
    """The paper's maximum absolute errors and mean errors of one field."""

    e_distance: float
    """max |d − d_gt| over interior points."""
    e_gradient: float
    """max ‖∇d − ∇d_gt‖ over interior points."""
    e_boundary: float
    """max ReLU(∇d · n) over boundary points."""
    mean_abs_distance: float
    """mean |d − d_gt|."""
    mean_rel_distance: float
    """mean |d − d_gt| / d_gt over points with d_gt > 1e-3."""
    mean_abs_gradient: float
    """mean ‖∇d − ∇d_gt‖."""

    def to_json(self) -> dict[str, float]:
        return asdict(self)


def evaluation_set(domain: Domain, reference: Reference, n_interior: int = 4000,
                   n_boundary: int = 2000, seed: int = EVAL_SEED) -> EvaluationSet:
    """Sample the evaluation points with a fixed seed and label them with the reference."""
    rng = np.random.default_rng(seed)
    interior = domain.sample_interior(n_interior, rng)
    dist, grad = reference(interior)
    boundary, normal = domain.sample_boundary(n_boundary, rng)
    return EvaluationSet(interior, dist, grad, boundary, normal)


def evaluate(field: Field, evalset: EvaluationSet) -> Metrics:
    """Compare the field with the ground truth of the evaluation set."""
    d, g = field(evalset.interior)
    _, gb = field(evalset.boundary)
    err = np.abs(d - evalset.distance)
    gerr = np.linalg.norm(g - evalset.gradient, axis=1)
    soner = np.maximum((gb * evalset.normal).sum(axis=1), 0.0)
    far = evalset.distance > 1e-3
    return Metrics(
        e_distance=float(err.max()), e_gradient=float(gerr.max()), e_boundary=float(soner.max()),
        mean_abs_distance=float(err.mean()),
        mean_rel_distance=float((err[far] / evalset.distance[far]).mean()),
        mean_abs_gradient=float(gerr.mean()))
