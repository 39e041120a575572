"""Where a descent step lands: projected on the joint limits, and slid along obstacles if asked.

``next_step`` is shared by the sequential and the batched descent.

A planner mode of its own (``DescentConfig.slide``), next to the pure descent that measures the
field: for each step q → q' whose end is not free, the step s = q' − q loses its component
against the obstacle's normal at q, n = ∇q c / |∇q c| (c the FCL clearance,
robot/collision.py): s ← s − min(0, s·n) n, i.e. it is projected onto the obstacle's tangent
plane. The slid step is then projected on the joint limits like any other; the certification
of the whole path stays as it is, so a slide that still touches is cut there.
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.results import DescentConfig


def next_step(domain: Domain, q: np.ndarray, q_next: np.ndarray, config: DescentConfig,
              low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Where the steps q [N, dof] → q_next [N, dof] land: clipped to [low, high] with
    ``project_limits``, and with ``slide`` slid along the obstacle they would enter (then
    clipped again)."""
    if config.project_limits:
        q_next = np.minimum(np.maximum(q_next, low), high)  # np.clip's numbers, less overhead
    if config.slide:
        q_next = slide_steps(domain, q, q_next)
        if config.project_limits:
            q_next = np.clip(q_next, low, high)
    return q_next


def slide_steps(domain: Domain, q: np.ndarray, q_next: np.ndarray) -> np.ndarray:
    """``q_next`` [N, dof] with each step from ``q`` [N, dof] that ends outside the free space
    slid along the nearest obstacle's tangent plane at q."""
    if not isinstance(domain, CSpaceDomain):
        raise InputError(f"the sliding descent needs a robot's configuration space (obstacle "
                         f"normals from FCL), not {domain.name!r}")
    blocked = np.flatnonzero(~domain.contains(q_next))
    if not len(blocked):
        return q_next
    _, grad = domain.robot.collision.clearance_gradient(q[blocked])
    norm = np.linalg.norm(grad, axis=1)
    ok = np.isfinite(norm) & (norm > 1e-12)
    rows = blocked[ok]
    n = grad[ok] / norm[ok, None]
    step = q_next[rows] - q[rows]
    into = np.minimum(0.0, np.einsum("ij,ij->i", step, n))
    out = q_next.copy()
    out[rows] = q[rows] + step - into[:, None] * n
    return out
