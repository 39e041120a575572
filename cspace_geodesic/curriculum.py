"""A training region that grows outward from the goal (off by default).

For the first ``iterations`` steps, the Eikonal and Soner points are drawn only from the part of
the domain within Euclidean radius r(t) of the goal, r growing linearly from ``start_fraction``
of the domain's reach to all of it. The field is fitted near the goal first and extended
outward, in the spirit of fast marching's causality.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .domain import Domain


@dataclass(frozen=True)
class GrowingRegion:
    """Radius schedule and restricted sampling around a goal."""

    domain: Domain
    goal: np.ndarray
    """Shape [dim]."""
    iterations: int
    """Steps until the region covers the whole domain."""
    start_fraction: float = 0.1
    """Radius at step 0, as a fraction of the farthest bounding-box corner's distance."""

    @property
    def reach(self) -> float:
        """Distance from the goal to the farthest corner of the domain's bounding box."""
        low, high = self.domain.bounds
        corners = np.array(np.meshgrid(*zip(low, high, strict=True))).reshape(
            self.domain.dim, -1).T
        return float(np.linalg.norm(corners - self.goal, axis=1).max())

    def radius(self, step: int) -> float:
        """r(step); the full reach from step ``iterations`` on."""
        t = min(1.0, step / max(self.iterations, 1))
        return self.reach * (self.start_fraction + (1 - self.start_fraction) * t)

    def active(self, step: int) -> bool:
        return step < self.iterations

    def sample_interior(self, n: int, step: int, rng: np.random.Generator) -> np.ndarray:
        """n uniform interior points within r(step) of the goal, [n, dim]."""
        return self._within(lambda k: (self.domain.sample_interior(k, rng), None), n, step)[0]

    def sample_boundary(self, n: int, step: int,
                        rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n uniform boundary points (with inward normals) within r(step) of the goal."""
        return self._within(lambda k: self.domain.sample_boundary(k, rng), n, step)

    def _within(self, draw, n: int, step: int, max_rounds: int = 1000):
        r = self.radius(step)
        pts, extra, count = [], [], 0
        for _ in range(max_rounds):
            p, e = draw(max(4 * n, 64))
            keep = np.linalg.norm(p - self.goal, axis=1) <= r
            pts.append(p[keep])
            if e is not None:
                extra.append(e[keep])
            count += int(keep.sum())
            if count >= n:
                break
        # a region that holds none of the sample (e.g. no boundary within r) gives fewer points
        p = np.concatenate(pts)[:n]
        return p, (np.concatenate(extra)[:n] if extra else None)
