"""A training region that grows outward from the goal (off by default).

For the first ``iterations`` steps, the Eikonal and Soner points are drawn only from the part of
the domain within distance r(t) of the goal, r growing linearly from ``start_fraction`` of the
domain's reach to all of it: the field is fitted near the goal first and extended outward, in
the spirit of fast marching's causality.

The distance that defines the region is either Euclidean (a ball, which crosses walls) or
*graph-geodesic* (samples/free_space_graph.py). The graph only decides which points are
trained when; no distance from it enters a loss.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cspace_geodesic.domains.base import Domain
from cspace_geodesic.samples.free_space_graph import FreeSpaceGraph

METRICS = ("euclidean", "graph")


class GrowingRegion:
    """Radius schedule and restricted sampling around a goal."""

    def __init__(self, domain: Domain, goal: np.ndarray, iterations: int,
                 metric: str = "graph", rng: np.random.Generator | None = None,
                 start_fraction: float = 0.1, pool_size: int = 2048,
                 neighbours: int = 12) -> None:
        if metric not in METRICS:
            raise ValueError(f"curriculum metric must be one of {METRICS}, got {metric!r}")
        self.domain, self.goal, self.iterations = domain, np.asarray(goal, float), iterations
        self.start_fraction = start_fraction
        self._distance: Callable[[np.ndarray], np.ndarray]
        if iterations == 0:
            self.reach, self._distance = 0.0, self._euclidean
        elif metric == "euclidean":
            low, high = domain.bounds
            corners = np.array(np.meshgrid(*zip(low, high, strict=True))).reshape(
                domain.dim, -1).T
            self.reach = float(np.linalg.norm(corners - self.goal, axis=1).max())
            self._distance = self._euclidean
        else:
            self._build_graph(rng or np.random.default_rng(0), pool_size, neighbours)
            self._distance = self._graph_distance

    # --- distances to the goal ------------------------------------------------------------
    def _euclidean(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(x - self.goal, axis=1)

    def _build_graph(self, rng: np.random.Generator, pool_size: int, neighbours: int) -> None:
        self._graph = FreeSpaceGraph(self.domain, self.goal, rng, pool_size, neighbours)
        self._node_distance = self._graph.distance_from([0])
        self.reach = float(self._node_distance[np.isfinite(self._node_distance)].max())

    def _graph_distance(self, x: np.ndarray) -> np.ndarray:
        return self._graph.distance_of_points(x, self._node_distance)

    # --- schedule and sampling --------------------------------------------------------------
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

    def _within(self, draw, n: int, step: int, max_rounds: int = 200):
        r = self.radius(step)
        pts, extra, count = [], [], 0
        for _ in range(max_rounds):
            p, e = draw(max(4 * n, 64))
            keep = self._distance(p) <= r
            pts.append(p[keep])
            if e is not None:
                extra.append(e[keep])
            count += int(keep.sum())
            if count >= n:
                break
        # a region that holds none of the sample (e.g. no boundary within r) gives fewer points
        p = np.concatenate(pts)[:n]
        return p, (np.concatenate(extra)[:n] if extra else None)
