"""Dense distance labels near the goal from a checked graph, made near-geodesic by shortcuts.

Nodes are the goal (node 0) and free configurations uniform in a ball of ``radius`` around it
(and, with ``space_nodes``, more uniform in the whole domain); each node is joined to its
``neighbours`` nearest, and a Dijkstra from the goal over the free edges gives the graph
distance D; edges are checked at the Domain's resolution (``checked_segments``, batched) only
where a shortest-path tree uses them (``lazy_shortest_paths``: the same distances as checking
every edge, from about 40 % of the edge checks on an MBM Panda problem, box-0001: 28 600 of
73 920). Graph distances
are upper bounds of the geodesic, 1.1–1.2× it on the panda (zig-zags through the nodes), which
a field with ‖∇d‖ = 1 cannot follow; so each node's label is shortened along its shortest-path
tree: d(x) = min over ancestors a of x that x sees (a free straight segment) of ‖x − a‖ + d(a),
the ancestors tried at tree depths 1, 2, 4, 8, … above x and the goal itself, in order of depth
(an ancestor's label is final before its descendants'). The labels are distance-only data
tuples (gradient NaN: ``data_loss`` skips their gradient term): the predecessor directions are
too noisy to be gradient labels (issue 26: neighbouring nodes' directions differ by a median
45°).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree
from tqdm.auto import tqdm

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.clearance_cost import ClearanceCost
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.certification import checked_segments
from cspace_geodesic.samples.goal_region import sample_around, sample_ball


@dataclass(frozen=True)
class GoalGraphConfig:
    """The graph of dense near-goal labels."""

    nodes: int = 10_000
    """Free nodes uniform in the ball around the goal."""
    radius: float = 2.0
    """Radius of the ball (the domain's units: rad)."""
    neighbours: int = 12
    """Edges per node to its nearest nodes."""
    shortcut: bool = True
    """Shorten the graph distances through visible ancestors (False: raw graph distances)."""
    spread: str = "volume"
    """How the nodes fill the ball: 'volume' (uniform in it: in many joints nearly all near the
    rim) or 'radius' (the distance to the goal uniform in [0, radius]: as many nodes per
    radial shell, so the final approach has nodes too)."""
    space_nodes: int = 0
    """More free nodes uniform in the whole domain, in the same graph (0: none): labels for
    starts far from the goal, outside the ball."""
    seed: int = 0
    """Seed of the nodes."""

    def __post_init__(self) -> None:
        if self.nodes < 1 or self.neighbours < 1 or self.space_nodes < 0:
            raise InputError(f"goal graph: nodes and neighbours must be >= 1 and space_nodes "
                             f">= 0, got {self.nodes}, {self.neighbours}, {self.space_nodes}")
        if not self.radius > 0:
            raise InputError(f"goal graph: radius must be > 0, got {self.radius}")
        if self.spread not in ("volume", "radius"):
            raise InputError(f"goal graph: spread must be 'volume' or 'radius', got "
                             f"{self.spread!r}")


@dataclass(frozen=True)
class GoalGraph:
    """The checked graph's nodes and their labels; node 0 is the goal."""

    nodes: np.ndarray
    """[N, dim]."""
    graph_distance: np.ndarray
    """Dijkstra distance to the goal through checked edges [N] (inf: cut off)."""
    label: np.ndarray
    """The shortened distance [N] (<= graph_distance; inf: cut off)."""
    visible: np.ndarray
    """Whether the straight segment from each node to the goal is free, bool [N]."""
    checked_segments: int
    """Segments checked to build it."""

    def dataset(self) -> Dataset:
        """The reachable nodes but the goal as distance-only tuples (gradient NaN)."""
        keep = np.isfinite(self.label)
        keep[0] = False
        points = self.nodes[keep]
        return Dataset(points, self.label[keep], np.full(points.shape, np.nan))


def sample_goal_ball(domain: Domain, goal: np.ndarray, radius: float, n: int,
                     rng: np.random.Generator, spread: str = "volume") -> np.ndarray:
    """n free points [n, dim] in the ball of ``radius`` around ``goal``: uniform in it
    (``spread`` 'volume', as ``samples.goal_region.sample_ball``), or with the distance to the
    goal uniform in [0, radius] ('radius'); InputError when the ball looks empty."""
    if spread == "volume":
        return sample_ball(domain, goal, radius, n, rng)
    return sample_around(domain, goal, n, rng, lambda m, g: radius * g.uniform(size=(m, 1)),
                         f"within {radius} rad (uniform in the radius)")


def goal_graph(domain: Domain, goal: np.ndarray, config: GoalGraphConfig = GoalGraphConfig(),
               progress: bool = False, cost: ClearanceCost | None = None) -> GoalGraph:
    """Build the graph and its labels (module docstring), the stages on a progress bar.
    goal: [dim]. ``cost``: the labels are clearance-aware costs (data/clearance_cost.py): a
    segment a → b costs ‖a − b‖ times the mean of 1/S at its ends (edges, the straight
    segments to the goal and to ancestors alike); None: lengths."""
    goal = np.asarray(goal, dtype=np.float64)
    bar = tqdm(total=4, desc="goal graph", unit="stage", disable=not progress, leave=False)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 11]))
    parts = [goal[None], sample_goal_ball(domain, goal, config.radius, config.nodes, rng,
                                          spread=config.spread)]
    if config.space_nodes:
        parts.append(domain.sample_interior(config.space_nodes, rng))
    nodes = np.concatenate(parts)
    bar.update()
    n = len(nodes)
    k = min(config.neighbours + 1, n)
    _, idx = cKDTree(nodes).query(nodes, k=k)
    a = np.repeat(np.arange(n), k - 1)
    b = np.asarray(idx)[:, 1:].reshape(-1)
    pairs = np.unique(np.sort(np.stack([a, b], axis=1), axis=1), axis=0)
    rate = None if cost is None else cost.slowness(domain, nodes)
    distance, pred, checked = lazy_shortest_paths(domain, nodes, pairs, rate)
    bar.update()
    visible = checked_segments(domain, nodes, np.broadcast_to(goal, nodes.shape))
    visible[0] = True
    bar.update()
    checked += n
    label = distance.copy()
    if config.shortcut:
        label, extra = shortcut_labels(domain, nodes, distance, pred, visible, rate)
        checked += extra
    bar.update()
    bar.close()
    return GoalGraph(nodes, distance, label, visible, checked)


def segment_cost(nodes: np.ndarray, a: np.ndarray | int, b: np.ndarray | int,
                 rate: np.ndarray | None = None) -> np.ndarray:
    """Cost of the segments between nodes ``a`` and ``b`` (index arrays that broadcast, or a
    node): their length, times the mean of the nodes' cost rates 1/S [N] at their ends (the
    trapezoid rule; ``rate`` None: lengths)."""
    length = np.linalg.norm(nodes[a] - nodes[b], axis=-1)
    return length if rate is None else length * 0.5 * (rate[a] + rate[b])


def lazy_shortest_paths(domain: Domain, nodes: np.ndarray, pairs: np.ndarray,
                        rate: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """Dijkstra from node 0 over the free edges among ``pairs`` (int [E, 2], rows sorted and
    unique), checking only the edges a shortest-path tree uses (LazyPRM's idea, for a whole
    tree): Dijkstra over every edge not yet refused, check the tree's unchecked edges in one
    batched call, drop the refused ones, repeat until the tree is all checked free. The
    distances are those of the fully checked graph (every free path is in each round's graph,
    and the last tree's paths are free), from a fraction of the checks (box-0001: 28 600 of
    73 920 edges in 13 rounds). ``rate``: the nodes' cost rates 1/S [N] (``segment_cost``;
    None: lengths). Returns distance [N], predecessors [N] (< 0: none) and the number of edges
    checked."""
    n = len(nodes)
    length = segment_cost(nodes, pairs[:, 0], pairs[:, 1], rate)
    key = pairs[:, 0] * n + pairs[:, 1]  # ascending: the rows are sorted and unique
    state = np.zeros(len(pairs), dtype=np.int8)  # 0 unchecked, 1 free, -1 refused
    while True:
        keep = state >= 0
        graph = csr_matrix((length[keep], (pairs[keep, 0], pairs[keep, 1])), shape=(n, n))
        distance, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
        child = np.flatnonzero(pred >= 0)
        low, high = np.minimum(pred[child], child), np.maximum(pred[child], child)
        edge = np.searchsorted(key, low * n + high)
        todo = edge[state[edge] == 0]
        if not len(todo):
            return distance, pred, int((state != 0).sum())
        free = checked_segments(domain, nodes[pairs[todo, 0]], nodes[pairs[todo, 1]])
        state[todo] = np.where(free, 1, -1)


def shortcut_labels(domain: Domain, nodes: np.ndarray, distance: np.ndarray, pred: np.ndarray,
                    visible: np.ndarray, rate: np.ndarray | None = None
                    ) -> tuple[np.ndarray, int]:
    """Labels [N] shortened through the ancestors each node sees (module docstring), and the
    number of segments checked. pred: Dijkstra predecessors from node 0 (< 0: none); ``rate``:
    the nodes' cost rates 1/S [N] (``segment_cost``; None: lengths)."""
    n = len(nodes)
    reach = np.isfinite(distance)
    parent = np.where(pred >= 0, pred, 0)
    depth = np.zeros(n, dtype=np.int64)
    order = np.argsort(distance)  # parents before children
    for i in order[1:]:
        if reach[i]:
            depth[i] = depth[parent[i]] + 1
    ancestors, jump = [], parent.copy()
    for _ in range(int(np.ceil(np.log2(max(2, depth.max() + 1))))):
        ancestors.append(jump)
        jump = jump[jump]
    label = distance.copy()
    direct = segment_cost(nodes, np.arange(n), 0, rate)
    label[visible & reach] = direct[visible & reach]
    tries = np.stack(ancestors, axis=1)  # [N, J]: depths 1, 2, 4, ... above (0: the goal)
    rows = np.nonzero(reach & ~visible)[0]
    ok = np.zeros((n, tries.shape[1]), dtype=bool)
    extra = 0
    if len(rows):
        a = np.repeat(rows, tries.shape[1])
        b = tries[rows].reshape(-1)
        useful = b != 0  # the goal was checked as ``visible``
        parent = useful & (np.arange(len(a)) % tries.shape[1] == 0)  # a checked tree edge
        sees = parent.copy()
        test = useful & ~parent
        sees[test] = checked_segments(domain, nodes[a[test]], nodes[b[test]])
        extra = int(test.sum())
        ok[rows] = sees.reshape(len(rows), -1)
    for level in range(1, depth.max() + 1):
        at = rows[depth[rows] == level]
        if not len(at):
            continue
        through = np.where(ok[at], segment_cost(nodes, at[:, None], tries[at], rate)
                           + label[tries[at]], np.inf)
        label[at] = np.minimum(label[at], through.min(axis=1))
    return label, extra
