"""Exact geodesic distance inside a polygon with holes: visibility graph + Dijkstra."""

from __future__ import annotations

import numpy as np
import shapely
from scipy.sparse.csgraph import shortest_path

from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.domains.endpoints import check_endpoint
from cspace_geodesic.domains.polygon import PolygonDomain


class ExactPolygonReference:
    """Geodesic distance d(x, goal) and its gradient for points x of a polygon domain.

    The shortest path from x to the goal is straight to some visible node (the goal, or a
    polygon vertex) and then along the visibility graph; d(x) = min over visible nodes v of
    |x - v| + D(v), and ∇d(x) is the unit vector from the minimising node to x.
    """

    def __init__(self, domain: PolygonDomain, goal: np.ndarray, chunk: int = 4096) -> None:
        goal = check_endpoint(domain, goal, "goal")
        self.domain = domain
        self.goal = goal
        self.chunk = chunk
        # node 0 is the goal, the rest are the polygon's vertices
        self.nodes = np.concatenate([goal[None], np.unique(domain.vertices(), axis=0)])
        m = len(self.nodes)
        i, j = np.triu_indices(m, k=1)
        visible = domain.segment_valid(self.nodes[i], self.nodes[j])
        weights = np.zeros((m, m))
        lengths = np.linalg.norm(self.nodes[i] - self.nodes[j], axis=1)
        weights[i[visible], j[visible]] = lengths[visible]
        weights[j[visible], i[visible]] = lengths[visible]
        self.node_distance = shortest_path(weights, method="D", directed=False, indices=0)

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance [N] and gradient [N, 2] at points x [N, 2] inside the domain."""
        x = as_points(x, 2)
        outside = ~self.domain.contains(x)
        if outside.any():
            raise InputError(f"{int(outside.sum())} of {len(x)} query points lie outside the "
                             f"domain {self.domain.name!r}, e.g. {x[outside][0].tolist()}")
        dist = np.empty(len(x))
        grad = np.empty((len(x), 2))
        for s in range(0, len(x), self.chunk):
            dist[s:s + self.chunk], grad[s:s + self.chunk] = self._query(x[s:s + self.chunk])
        return dist, grad

    def _query(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, m = len(x), len(self.nodes)
        reachable = np.isfinite(self.node_distance)
        nodes = self.nodes[reachable]
        delta = x[:, None, :] - nodes[None, :, :]  # [n, m', 2]
        length = np.linalg.norm(delta, axis=2)
        segs = np.stack([np.broadcast_to(x[:, None, :], delta.shape),
                         np.broadcast_to(nodes[None], delta.shape)], axis=2)
        visible = shapely.covers(self.domain.polygon, shapely.linestrings(segs.reshape(-1, 2, 2)))
        visible = visible.reshape(n, len(nodes)) | (length < 1e-12)
        total = np.where(visible, length + self.node_distance[reachable][None, :], np.inf)
        best = np.argmin(total, axis=1)
        dist = total[np.arange(n), best]
        if not np.all(np.isfinite(dist)):
            raise RuntimeError(f"{int((~np.isfinite(dist)).sum())} points see no graph node "
                               f"(of {m}); is the goal in another connected component?")
        d = delta[np.arange(n), best]
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        grad = np.divide(d, norm, out=np.zeros_like(d), where=norm > 0)
        return dist, grad
