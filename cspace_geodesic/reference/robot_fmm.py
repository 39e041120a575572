"""Ground truth for low-DOF robots: fast marching on the rasterised configuration space."""

from __future__ import annotations

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.reference.fmm import FmmGrid, fmm_distance


def robot_fmm_reference(domain: CSpaceDomain, goal: np.ndarray | None = None,
                        cells_per_axis: int = 256) -> FmmGrid:
    """Geodesic joint-space distance to ``goal`` (default: the robot's goal) on a grid.

    Every grid cell is classified with FCL (``domain.contains``); the grid spans the joint
    limits, so they are respected. Query the result at points [N, dof] -> [N] (interpolated;
    NaN next to obstacles). Only for dof <= 3: the grid has ``cells_per_axis ** dof`` cells.
    """
    if domain.dim > 3:
        raise InputError(f"{domain.name}: a grid reference needs at most 3 joints, the robot has "
                         f"{domain.dim}; use OMPL paths instead")
    goal = domain.robot.goal if goal is None else np.asarray(goal, dtype=np.float64)
    return fmm_distance(domain, goal, cells_per_axis=cells_per_axis)
