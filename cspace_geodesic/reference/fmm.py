"""Grid reference by fast marching (scikit-fmm) for any low-dimensional Domain."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfmm
from scipy.interpolate import RegularGridInterpolator

from cspace_geodesic.core.errors import as_points
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.endpoints import check_endpoint


@dataclass(frozen=True)
class FmmGrid:
    """Geodesic distance to a goal on a regular grid over a domain's bounds."""

    axes: tuple[np.ndarray, ...]
    """Grid coordinates per dimension, each [n_k]."""
    distance: np.ndarray
    """Distance per cell, shape [n_1, ..., n_dim]; NaN outside the domain."""

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Linearly interpolated distance at points x [N, dim] -> [N]; NaN near obstacles."""
        x = as_points(x, len(self.axes))
        return RegularGridInterpolator(self.axes, self.distance, bounds_error=False)(x)


def fmm_distance(domain: Domain, goal: np.ndarray, cells_per_axis: int = 401,
                 order: int = 2) -> FmmGrid:
    """Fast-marching geodesic distance to ``goal`` on a grid; cells outside are obstacles."""
    goal = check_endpoint(domain, goal, "goal")
    low, high = domain.bounds
    axes = tuple(np.linspace(low[k], high[k], cells_per_axis) for k in range(domain.dim))
    spacing = np.array([a[1] - a[0] for a in axes])
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    flat = mesh.reshape(-1, domain.dim)
    free = domain.contains(flat).reshape(mesh.shape[:-1])
    radius = 1.5 * spacing.max()
    phi = np.linalg.norm(mesh - goal, axis=-1) - radius
    dist = skfmm.distance(np.ma.MaskedArray(phi, ~free), dx=spacing, order=order)
    out = np.where(free & ~np.ma.getmaskarray(dist), np.ma.getdata(dist) + radius, np.nan)
    inside = phi < 0
    out[inside] = np.linalg.norm(mesh - goal, axis=-1)[inside]
    return FmmGrid(axes=axes, distance=out)
