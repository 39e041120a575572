"""A robot field against its fast-marching reference (dof <= 3): the paper's errors, relative."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from cspace_geodesic.data.dataset import Reference
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.metrics import EvaluationSet, Metrics, evaluate, evaluation_set
from cspace_geodesic.reference.fmm import FmmGrid
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference


def fmm_with_gradient(grid: FmmGrid) -> Reference:
    """points [N, dof] -> (FMM distance [N], unit gradient [N, dof]); NaN next to obstacles."""
    parts = np.gradient(grid.distance, *grid.axes)
    parts = parts if isinstance(parts, list | tuple) else [parts]
    interps = [RegularGridInterpolator(grid.axes, p, bounds_error=False) for p in parts]

    def reference(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.stack([f(x) for f in interps], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            g = g / np.linalg.norm(g, axis=1, keepdims=True)
        return grid(x), g

    return reference


@dataclass(frozen=True)
class FmmMetrics:
    """Field vs FMM on the fixed evaluation set (points where the grid is defined)."""

    metrics: Metrics
    """The paper's errors (absolute, rad)."""
    max_distance: float
    """Largest FMM distance to the goal over the grid."""
    e_distance_relative: float
    """max |d − d_fmm| / max_distance."""
    mean_distance_relative: float
    """mean |d − d_fmm| / max_distance."""
    points: int
    """Evaluation points used (finite FMM value and gradient)."""

    def to_json(self) -> dict:
        return {**asdict(self), "metrics": self.metrics.to_json()}


def fmm_metrics(field: Field, grid: FmmGrid | None = None, cells: int = 256) -> FmmMetrics:
    """Compare ``field`` (on a CSpaceDomain) with the FMM reference of its goal."""
    domain = field.domain
    assert isinstance(domain, CSpaceDomain)
    grid = grid or robot_fmm_reference(domain, field.goal, cells)
    full = evaluation_set(domain, fmm_with_gradient(grid))
    ok = np.isfinite(full.distance) & np.all(np.isfinite(full.gradient), axis=1)
    evalset = EvaluationSet(full.interior[ok], full.distance[ok], full.gradient[ok],
                            full.boundary, full.normal)
    m = evaluate(field, evalset)
    top = float(np.nanmax(grid.distance))
    return FmmMetrics(m, top, m.e_distance / top, m.mean_abs_distance / top, int(ok.sum()))
