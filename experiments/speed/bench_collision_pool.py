"""The data stage's state checks (issue 42, items 1 and 4), on an MBM scene (box-0001: the Panda
and its box, imported from benchmarks/mbm/panda):

- ``in_collision`` of 4000 configurations near the goal (the goal graph's kind: most are
  free, so every pair is tested) with the per-configuration loop (coal's naive broad phase,
  one thread) and with pinocchio's ``computeCollisionsInParallel`` on 1 and 2 threads;
- the goal graph's edges: every candidate edge checked (what ``goal_graph`` did before issue
  42) against ``lazy_shortest_paths`` (only the edges its shortest-path trees use); the
  distances must agree (asserted), the checked edges are in ``extra_info``.

Run: OMP_NUM_THREADS=2 SPEED_THREADS=2 .venv/bin/python -m pytest \
    experiments/speed/bench_collision_pool.py \
    --benchmark-json=experiments/results/speed/collision_pool.json
"""

from __future__ import annotations

import tempfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from cspace_geodesic.data.goal_graph import lazy_shortest_paths, sample_goal_ball
from cspace_geodesic.domains.certification import checked_segments
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.problem_queries import QueryConfig, import_problem
from cspace_geodesic.robot.moveit_import import find_problems

ROOT = Path(__file__).resolve().parents[2]


@cache
def box_domain() -> CSpaceDomain:
    problem = find_problems(ROOT / "benchmarks" / "mbm" / "panda", ["box"], 1)[0]
    toml, message = import_problem(QueryConfig(robot=str(ROOT / "robots" / "panda_mbm.toml")),
                                   problem, Path(tempfile.mkdtemp(prefix="bench-pool-")))
    assert toml is not None, message
    return CSpaceDomain.from_toml(toml)


@cache
def near_goal(n: int) -> np.ndarray:
    d = box_domain()
    return d.robot.goal + np.random.default_rng(0).uniform(-1.0, 1.0, size=(n, d.dim))


@pytest.mark.parametrize("variant", ["loop", "pool-1", "pool-2"])
def bench_in_collision(benchmark, variant: str) -> None:
    """4000 configurations within 1 rad of the goal in every joint."""
    benchmark.group = "in_collision, 4000 configurations near the goal (box-0001)"
    scene = box_domain().robot.collision.pinocchio
    q = near_goal(4000)
    reference = scene.in_collision(q, threads=1)
    if variant == "loop":
        out = benchmark(lambda: scene.in_collision(q, threads=1))
    else:
        threads = int(variant.split("-")[1])
        if threads == 1:  # in_collision keeps the loop on one thread: call the pool directly
            import pinocchio as pin

            pool = scene._collision_pool(1)
            configs = scene.pin_configurations(q).T
            out = benchmark(lambda: np.asarray(pin.computeCollisionsInParallel(
                1, pool, configs, True), dtype=bool))
        else:
            out = benchmark(lambda: scene.in_collision(q, threads=threads))
    np.testing.assert_array_equal(out, reference)
    benchmark.extra_info["colliding"] = float(reference.mean())


@cache
def graph(nodes: int = 2000, neighbours: int = 12) -> tuple[np.ndarray, np.ndarray]:
    d = box_domain()
    points = np.concatenate([d.robot.goal[None], sample_goal_ball(
        d, d.robot.goal, 2.0, nodes, np.random.default_rng(1))])
    _, idx = cKDTree(points).query(points, k=neighbours + 1)
    a, b = np.repeat(np.arange(len(points)), neighbours), idx[:, 1:].reshape(-1)
    return points, np.unique(np.sort(np.stack([a, b], axis=1), axis=1), axis=0)


def _every_edge(domain, nodes, pairs) -> tuple[np.ndarray, int]:
    free = checked_segments(domain, nodes[pairs[:, 0]], nodes[pairs[:, 1]])
    p = pairs[free]
    length = np.linalg.norm(nodes[p[:, 0]] - nodes[p[:, 1]], axis=1)
    m = csr_matrix((length, (p[:, 0], p[:, 1])), shape=(len(nodes),) * 2)
    return dijkstra(m, directed=False, indices=0), len(pairs)


@pytest.mark.parametrize("variant", ["every edge", "lazy"])
def bench_goal_graph_edges(benchmark, variant: str) -> None:
    """The Dijkstra distances of a 2001-node goal graph (12 neighbours, 2 rad ball)."""
    benchmark.group = "goal graph edges, 2001 nodes (box-0001)"
    d = box_domain()
    nodes, pairs = graph()
    reference, _ = _every_edge(d, nodes, pairs)
    if variant == "lazy":
        distance, _, checked = benchmark.pedantic(
            lambda: lazy_shortest_paths(d, nodes, pairs), rounds=3, iterations=1)
    else:
        distance, checked = benchmark.pedantic(lambda: _every_edge(d, nodes, pairs),
                                               rounds=3, iterations=1)
    np.testing.assert_allclose(distance, reference, rtol=1e-12)
    benchmark.extra_info.update(edges=len(pairs), checked=checked)
