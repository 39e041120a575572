"""A k-nearest-neighbour graph over uniform free points, edges kept where the Domain's segment
check passes: graph-geodesic distances without any ground truth (a PRM-style roadmap)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from cspace_geodesic.domains.base import Domain


class FreeSpaceGraph:
    """Nodes: the goal (node 0) and ``pool_size`` uniform free points; weights: edge lengths.

    Each undirected k-NN edge is checked once (mutual neighbours share one segment check), in
    ``domain.segment_valid``, which works in chunks of bounded memory: a 20 000-node roadmap
    needs no more memory than its edge list (experiments/speed/memory.py)."""

    def __init__(self, domain: Domain, goal: np.ndarray, rng: np.random.Generator,
                 pool_size: int = 2048, neighbours: int = 12) -> None:
        self.domain = domain
        self.nodes = np.concatenate([np.asarray(goal, float)[None],
                                     domain.sample_interior(pool_size, rng)])
        self._tree = cKDTree(self.nodes)
        dist, idx = self._tree.query(self.nodes, k=neighbours + 1)
        n = len(self.nodes)
        i = np.repeat(np.arange(n), neighbours)
        j, w = idx[:, 1:].ravel(), dist[:, 1:].ravel()
        keep = j < n  # cKDTree pads missing neighbours with index n (fewer points than k)
        i, j, w = i[keep], j[keep], w[keep]
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        _, first = np.unique(lo * n + hi, return_index=True)  # one entry per undirected edge
        i, j, w = lo[first], hi[first], w[first]
        ok = domain.segment_valid(self.nodes[i], self.nodes[j])
        self._graph = csr_matrix((w[ok], (i[ok], j[ok])), shape=(n, n))

    def distance_from(self, sources: list[int] | np.ndarray) -> np.ndarray:
        """Graph distance of every node to the nearest of ``sources`` (node indices), [M]."""
        return dijkstra(self._graph, directed=False, indices=np.asarray(sources), min_only=True)

    def distance_of_points(self, x: np.ndarray, node_distance: np.ndarray,
                           k: int = 4) -> np.ndarray:
        """min over the k nearest nodes q in sight of x of D(q) + |x − q| (inf if none), [N]."""
        dist, idx = self._tree.query(x, k=k)
        rows = np.repeat(np.arange(len(x)), k)
        ok = self.domain.segment_valid(x[rows], self.nodes[idx.ravel()]).reshape(len(x), k)
        return np.where(ok, dist + node_distance[idx], np.inf).min(axis=1)

    def farthest_points(self, n: int) -> np.ndarray:
        """Greedy farthest-point placement: each next node is the one farthest (in graph
        distance) from the goal and from the nodes already chosen. Shape [n, dim]."""
        dist = self.distance_from([0])
        chosen: list[int] = []
        for _ in range(n):
            i = int(np.argmax(np.where(np.isfinite(dist), dist, -1.0)))
            chosen.append(i)
            dist = np.minimum(dist, self.distance_from([i]))
        return self.nodes[chosen]
