"""A lazy roadmap rooted at the goal: many data paths from one graph, edges checked in batches.

Nodes are the goal (node 0), uniform free configurations, free configurations in balls around
the goal (the final approach, where uniform nodes are rare) and the starts; each node is joined
to its ``neighbours`` nearest (Euclidean). An edge is checked only when it lies on a current
shortest path from a start to the goal (LazyPRM's idea): every round runs one Dijkstra from the
goal, collects the unchecked edges of all starts' paths and checks them in one batched call
(``certify_segments`` at the Domain's resolution), until every start's path is made of checked
edges or the start is cut off. Batched checks cost a fraction of OMPL's per-state callbacks
(experiments/data_paths.py), and all paths come from one shortest-path tree, so they agree with
each other where they meet.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import checked_segments
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.samples.goal_region import sample_ball

log = logging.getLogger(__name__)
_UNKNOWN, _FREE, _BLOCKED = 0, 1, -1


@dataclass(frozen=True)
class RoadmapConfig:
    """The roadmap's nodes and edges."""

    nodes: int = 3000
    """Uniform free nodes."""
    goal_nodes: int = 750
    """Free nodes per ball around the goal."""
    goal_radii: tuple[float, ...] = (0.3, 1.0, 2.0)
    """Radii of the balls around the goal (rad)."""
    neighbours: int = 12
    """Edges from each node to its nearest nodes."""
    max_rounds: int = 2000
    """Dijkstra-and-check rounds before the search gives up (its starts then count as not
    connected)."""

    def __post_init__(self) -> None:
        for name in ("nodes", "goal_nodes", "neighbours", "max_rounds"):
            n = getattr(self, name)
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise InputError(f"roadmap field {name!r} must be an integer >= 1, got {n!r}")
        if not all(np.isfinite(r) and r > 0 for r in self.goal_radii):
            raise InputError(f"roadmap goal_radii must be numbers > 0, got "
                             f"{list(self.goal_radii)}")


class LazyRoadmap:
    """A k-nearest-neighbour graph over free configurations; node 0 is the goal."""

    def __init__(self, domain: CSpaceDomain, goal: np.ndarray, rng: np.random.Generator,
                 config: RoadmapConfig = RoadmapConfig()) -> None:
        self.domain, self.config = domain, config
        goal = np.asarray(goal, dtype=np.float64)
        parts = [goal[None], domain.sample_interior(config.nodes, rng)]
        parts += [sample_ball(domain, goal, r, config.goal_nodes, rng) for r in config.goal_radii]
        self.nodes = np.concatenate(parts)
        """Node configurations [M, dof]; row 0 is the goal."""
        self._edges: dict[int, int] = {}
        self._ends = np.zeros((0, 2), dtype=np.int64)
        self._state = np.zeros(0, dtype=np.int8)
        self._join(np.arange(len(self.nodes)))
        self.checked_points = 0
        """Configurations checked so far (for reports)."""

    def add_nodes(self, points: np.ndarray) -> np.ndarray:
        """Add free configurations [k, dof] (e.g. starts), each joined to its nearest nodes;
        returns their node indices [k]."""
        first = len(self.nodes)
        self.nodes = np.concatenate([self.nodes, np.asarray(points, dtype=np.float64)])
        new = np.arange(first, len(self.nodes))
        self._join(new)
        return new

    def _join(self, new: np.ndarray) -> None:
        """Edges from each node of ``new`` to its nearest nodes (all nodes), each once."""
        n = len(self.nodes)
        k = min(self.config.neighbours + 1, n)
        _, idx = cKDTree(self.nodes).query(self.nodes[new], k=k)
        idx = np.asarray(idx).reshape(len(new), k)
        self._edges = {int(a) * n + int(b): e for e, (a, b) in enumerate(self._ends)}
        ends = []
        for a, row in zip(new, idx, strict=True):
            for b in row:
                if b == a or b >= n:
                    continue
                key = int(min(a, b)) * n + int(max(a, b))
                if key not in self._edges:
                    self._edges[key] = len(self._edges)
                    ends.append((min(a, b), max(a, b)))
        self._ends = np.concatenate([self._ends, np.array(ends, dtype=np.int64).reshape(-1, 2)])
        self._state = np.concatenate([self._state, np.zeros(len(ends), dtype=np.int8)])
        self._n_keyed = n

    def _edge(self, a: int, b: int) -> int:
        return self._edges[min(a, b) * self._n_keyed + max(a, b)]

    def paths_to_goal(self, sources: np.ndarray) -> list[np.ndarray | None]:
        """For each source node, the waypoints [K, dof] of its shortest path to the goal made
        only of checked free edges, or None when the roadmap cannot connect it."""
        sources = np.asarray(sources, dtype=np.int64)
        a, b = self._ends[:, 0], self._ends[:, 1]
        length = np.linalg.norm(self.nodes[a] - self.nodes[b], axis=1)
        for _ in range(self.config.max_rounds):
            usable = self._state != _BLOCKED
            graph = csr_matrix((np.maximum(length[usable], 1e-12), (a[usable], b[usable])),
                               shape=(len(self.nodes),) * 2)
            dist, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
            routes = [self._route(int(s), pred) if np.isfinite(dist[s]) else None
                      for s in sources]
            todo = sorted({e for r in routes if r is not None for e in r[1]
                           if self._state[e] == _UNKNOWN})
            if not todo:
                return [None if r is None else self.nodes[r[0]] for r in routes]
            todo_arr = np.array(todo)
            ok = checked_segments(self.domain, self.nodes[a[todo_arr]], self.nodes[b[todo_arr]])
            if self.domain.resolution:  # an exact domain (polygon) checks segments whole
                self.checked_points += int(np.ceil(length[todo_arr]
                                                   / self.domain.resolution).sum())
            self._state[todo_arr] = np.where(ok, _FREE, _BLOCKED)
        done = [r is not None and bool(np.all(self._state[r[1]] == _FREE)) for r in routes]
        log.warning("%s: the lazy roadmap search did not settle in %d rounds; %d unsettled "
                    "starts count as not connected", self.domain.name, self.config.max_rounds,
                    done.count(False))
        return [self.nodes[r[0]] if ok else None for r, ok in zip(routes, done, strict=True)]

    def block(self, a: np.ndarray, b: np.ndarray) -> int:
        """Mark the edges between the nodes at configurations ``a`` and ``b`` [dof] blocked (a
        segment of a route that a finer check refused); returns how many were marked."""
        tree = cKDTree(self.nodes)
        marked = 0
        for u in tree.query_ball_point(np.asarray(a, dtype=np.float64), 1e-12):
            for v in tree.query_ball_point(np.asarray(b, dtype=np.float64), 1e-12):
                e = self._edges.get(min(u, v) * self._n_keyed + max(u, v))
                if e is not None:
                    self._state[e] = _BLOCKED
                    marked += 1
        return marked

    def settled_nodes(self) -> np.ndarray:
        """Indices [k] of the nodes joined to the goal by edges already checked free (the goal
        included): a start placed on one of them has its path without another check."""
        a, b = self._ends[:, 0], self._ends[:, 1]
        free = self._state == _FREE
        length = np.linalg.norm(self.nodes[a[free]] - self.nodes[b[free]], axis=1)
        graph = csr_matrix((np.maximum(length, 1e-12), (a[free], b[free])),
                           shape=(len(self.nodes),) * 2)
        return np.flatnonzero(np.isfinite(dijkstra(graph, directed=False, indices=0)))

    def _route(self, source: int, pred: np.ndarray) -> tuple[list[int], list[int]]:
        """The node indices from ``source`` to the goal and the edges between them."""
        nodes = [source]
        while nodes[-1] != 0:
            nodes.append(int(pred[nodes[-1]]))
        return nodes, [self._edge(u, v) for u, v in zip(nodes[:-1], nodes[1:], strict=True)]
