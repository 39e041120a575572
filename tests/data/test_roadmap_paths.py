"""Data paths from the lazy roadmap: certified, near-geodesic, deterministic, failures named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.goal_paths import (
    ROADMAP,
    PathDataConfig,
    ompl_path_data,
    retry_starts,
    roadmap_paths,
)
from cspace_geodesic.data.roadmap import LazyRoadmap, RoadmapConfig
from cspace_geodesic.data.shortcut import shortcut_paths
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.reference.ompl import path_length
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference
from tests.robot_fixtures import robot_domain

SMALL = RoadmapConfig(nodes=600, goal_nodes=150, neighbours=10)


def _config(**kw) -> PathDataConfig:
    return PathDataConfig(**{"paths": 6, "planner": ROADMAP, "roadmap": SMALL, **kw})


def test_roadmap_paths_are_proven_and_near_the_fmm_geodesic(tmp_path):
    domain = robot_domain("planar2")
    goal = domain.robot.goal
    data = ompl_path_data(domain, None, _config(), cache_dir=tmp_path)
    assert data.n_paths == 6 and data.failures == 0
    fmm = robot_fmm_reference(domain, goal, cells_per_axis=256)
    for path in data.paths:
        assert np.array_equal(path[-1], goal)
        assert domain.contains(path[:1])[0]
        assert first_invalid_segment(domain, path, subdivision=4, prove=True) is None
        # shortest within the grid's error (a few percent), never much longer
        assert path_length(path) <= 1.05 * fmm(path[:1])[0] + 0.05
    assert len(data.dataset) > 0


def test_roadmap_paths_are_deterministic(tmp_path):
    domain = robot_domain("planar2")
    a = ompl_path_data(domain, None, _config(seed=3), use_cache=False)
    b = ompl_path_data(domain, None, _config(seed=3), use_cache=False)
    assert len(a.paths) == len(b.paths)
    assert all(np.array_equal(p, q) for p, q in zip(a.paths, b.paths, strict=True))


def test_shortcuts_never_lengthen_and_stay_proven():
    domain = robot_domain("planar2")
    goal = domain.robot.goal
    rng = np.random.default_rng(1)
    roadmap = LazyRoadmap(domain, goal, rng, SMALL)
    routes = roadmap.paths_to_goal(roadmap.add_nodes(domain.sample_interior(5, rng)))
    paths = [r for r in routes if r is not None]
    assert paths
    for path in paths:
        assert first_invalid_segment(domain, path, subdivision=4, prove=True) is None
    short = shortcut_paths(domain, paths, rng, rounds=30, prove=True)
    for before, after in zip(paths, short, strict=True):
        assert np.array_equal(after[0], before[0]) and np.array_equal(after[-1], before[-1])
        assert path_length(after) <= path_length(before) + 1e-9
        assert first_invalid_segment(domain, after, subdivision=4, prove=True) is None
    assert sum(path_length(a) for a in short) < sum(path_length(b) for b in paths)


def test_a_roadmap_that_cannot_connect_names_the_failed_starts(tmp_path):
    domain = robot_domain("planar2")
    sparse = RoadmapConfig(nodes=1, goal_nodes=1, goal_radii=(0.05,), neighbours=1)
    with pytest.raises(InputError, match=r"starts failed \(first: \[.*roadmap more nodes"):
        ompl_path_data(domain, None, _config(roadmap=sparse, max_failures=0),
                       cache_dir=tmp_path)
    assert not [f for f in tmp_path.iterdir() if f.suffix == ".npz"]


def test_bad_roadmap_config():
    with pytest.raises(InputError, match="neighbours"):
        RoadmapConfig(neighbours=0)
    with pytest.raises(InputError, match="goal_radii"):
        RoadmapConfig(goal_radii=(0.5, -1.0))
    with pytest.raises(InputError, match="shortcut_rounds"):
        PathDataConfig(shortcut_rounds=-1)


def test_a_search_out_of_rounds_returns_only_checked_paths(caplog):
    """Out of rounds, no error: a start is connected only by edges that were checked free."""
    domain = robot_domain("planar2")
    rng = np.random.default_rng(2)
    roadmap = LazyRoadmap(domain, domain.robot.goal, rng,
                          RoadmapConfig(nodes=600, goal_nodes=150, neighbours=10, max_rounds=1))
    routes = roadmap.paths_to_goal(roadmap.add_nodes(domain.sample_interior(6, rng)))
    assert len(routes) == 6 and "did not settle in 1 rounds" in caplog.text
    for r in routes:
        if r is not None:
            assert first_invalid_segment(domain, r, subdivision=1) is None


def test_the_hybrid_repairs_a_polygon_field_through_the_roadmap():
    import cspace_geodesic as cg
    from cspace_geodesic.planning.planner import NeuralPlanner
    from cspace_geodesic.planning.results import DescentConfig

    domain = cg.load_domain("non_convex")
    goal = np.array([-0.5, 0.5])
    run = cg.train_polygon(domain, goal=goal, data_size=0, noise=0.0,
                           config=cg.TrainConfig(seed=0, min_iterations=20, max_iterations=20),
                           progress=False)
    planner = NeuralPlanner(run.field, DescentConfig(max_steps=2, repair_budget=1e-6,
                                                     repair_attempts=1))
    result = planner.plan_hybrid(np.array([0.8, -0.8]))
    assert result.success and result.repaired_by == "roadmap"
    assert first_invalid_segment(domain, result.path) is None


ISLAND_SCENE = """
name = "planar2_island"
urdf = "{urdf}"
joints = ["joint1", "joint2"]
goal = "reach_left"

[configurations]
reach_left = [2.4, -0.6]
in_the_island = [0.6, 0.0]

[[scene.obstacles]]
name = "post_a"
type = "cylinder"
radius = 0.08
length = 0.4
position = [1.112, 0.943, 0.0]

[[scene.obstacles]]
name = "post_b"
type = "cylinder"
radius = 0.08
length = 0.4
position = [1.282, 0.695, 0.0]

[[scene.obstacles]]
name = "box"
type = "box"
size = [0.4, 0.4, 0.4]
position = [-0.2, 1.3, 0.0]
"""
"""Two posts either side of the straight arm at q = (0.6, 0): link 2 threads between them, in a
pocket of the free space closed on every side (a flood fill of a 700² grid finds it closed)."""


def test_starts_cut_off_from_the_goal_are_replaced_by_connected_nodes(tmp_path):
    from cspace_geodesic.domains.cspace import CSpaceDomain

    urdf = Path(__file__).resolve().parents[2] / "robots" / "planar2.urdf"
    (tmp_path / "island.toml").write_text(ISLAND_SCENE.format(urdf=urdf))
    domain = CSpaceDomain.from_toml(tmp_path / "island.toml")
    island = np.array(domain.robot.config.named("in_the_island"))
    goal = domain.robot.goal
    spread = np.random.default_rng(0)

    def endpoints(need: int) -> np.ndarray:  # the island first, then spread-out free starts
        starts = np.concatenate([island[None], domain.sample_interior(need - 1, spread)])
        return np.stack([starts, np.broadcast_to(goal, starts.shape)], axis=1)

    paths, failures, _ = roadmap_paths(domain, goal, _config(paths=4, max_failures=1),
                                       endpoints)
    assert failures == 1 and len(paths) == 4
    for path in paths:
        assert np.array_equal(path[-1], goal) and not np.allclose(path[0], island)
        assert first_invalid_segment(domain, path, subdivision=4, prove=True) is None


def test_retry_starts_are_settled_spread_and_in_the_shell():
    domain = robot_domain("planar2")
    goal = domain.robot.goal
    rng = np.random.default_rng(2)
    roadmap = LazyRoadmap(domain, goal, rng, SMALL)
    roadmap.paths_to_goal(roadmap.add_nodes(domain.sample_interior(6, rng)))
    settled = roadmap.nodes[roadmap.settled_nodes()]
    assert len(settled) > 10 and np.array_equal(settled[0], goal)
    picked = retry_starts(roadmap, goal, 3, _config(), [], rng)
    assert all(np.any(np.all(settled == q, axis=1)) for q in picked)
    far = np.linalg.norm(settled - goal, axis=1).max()
    assert np.linalg.norm(picked[0] - goal) == pytest.approx(far)
    shell = retry_starts(roadmap, goal, 2, _config(shell=(0.3, 1.5)), [], rng)
    if shell is not None:
        assert np.all((np.linalg.norm(shell - goal, axis=1) >= 0.3)
                      & (np.linalg.norm(shell - goal, axis=1) <= 1.5))
    assert retry_starts(roadmap, goal, len(settled) + 1, _config(), [], rng) is None


def test_a_blocked_route_edge_is_avoided_afterwards():
    domain = robot_domain("planar2")
    goal = domain.robot.goal
    rng = np.random.default_rng(4)
    roadmap = LazyRoadmap(domain, goal, rng, SMALL)
    node = roadmap.add_nodes(domain.sample_interior(1, rng))
    (route,) = roadmap.paths_to_goal(node)
    assert route is not None and len(route) > 2
    assert roadmap.block(route[0], route[1]) == 1
    (again,) = roadmap.paths_to_goal(node)
    assert again is None or not np.array_equal(again[1], route[1])
    assert roadmap.block(route[0], route[0] + 1.0) == 0  # no node there: nothing marked
