"""Any batch in bounded memory: the batched queries work in chunks of ``chunk_size`` rows, and a
large batch gives the same answer chunked and whole (core/chunking.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from cspace_geodesic import CSpaceDomain, InputError, load_domain
from cspace_geodesic.core.chunking import chunk_slices, ragged_ranges, weighted_groups
from cspace_geodesic.robot.kinematics import Kinematics
from cspace_geodesic.robot.pinocchio_scene import PinocchioScene
from cspace_geodesic.samples.free_space_graph import FreeSpaceGraph

CHUNK = 7


@pytest.fixture
def planar2() -> CSpaceDomain:
    return CSpaceDomain.from_toml("robots/planar2.toml")


@pytest.fixture
def largest_batch(monkeypatch) -> list[int]:
    """Records the size of every batch that reaches forward kinematics of a collision query
    (pinocchio's object poses and collision checks, pytorch-kinematics' link poses of the
    clearance gradient)."""
    seen: list[int] = []
    link_poses, object_poses = Kinematics.link_poses, PinocchioScene.object_poses

    def spy(self, q, links=None):
        seen.append(len(np.atleast_2d(q)))
        return link_poses(self, q, links)

    def spy_poses(self, q):
        seen.append(len(np.atleast_2d(q)))
        return object_poses(self, q)

    def spy_collision(self, q):
        seen.append(len(np.atleast_2d(q)))
        return in_collision(self, q)

    in_collision = PinocchioScene.in_collision
    monkeypatch.setattr(Kinematics, "link_poses", spy)
    monkeypatch.setattr(PinocchioScene, "object_poses", spy_poses)
    monkeypatch.setattr(PinocchioScene, "in_collision", spy_collision)
    return seen


def configurations(domain: CSpaceDomain, n: int) -> np.ndarray:
    low, high = domain.bounds
    return np.random.default_rng(0).uniform(low, high, size=(n, domain.dim))


def test_collision_queries_chunked_equal_whole(planar2, largest_batch) -> None:
    q = configurations(planar2, 500)
    col = planar2.robot.collision
    whole_hit, whole_c = col.in_collision(q), col.clearance(q)
    whole_d, whole_g = col.clearance_gradient(q[:100])
    assert max(largest_batch) == 500
    largest_batch.clear()
    col.chunk_size = CHUNK
    np.testing.assert_array_equal(col.in_collision(q), whole_hit)
    c = col.clearance(q)
    for name in ("distance", "point_link", "point_other", "link", "other", "other_is_link"):
        np.testing.assert_array_equal(getattr(c, name), getattr(whole_c, name), err_msg=name)
    d, g = col.clearance_gradient(q[:100])
    np.testing.assert_array_equal(d, whole_d)
    np.testing.assert_allclose(g, whole_g, rtol=0, atol=1e-12)
    assert max(largest_batch) <= CHUNK
    assert whole_hit.any() and not whole_hit.all()


def test_domain_queries_chunked_equal_whole(planar2, largest_batch) -> None:
    rng = np.random.default_rng(1)
    a = planar2.sample_interior(300, rng)
    b = np.clip(a + rng.normal(scale=0.5, size=a.shape), *planar2.bounds)
    x = configurations(planar2, 2000)
    whole = planar2.contains(x), planar2.segment_valid(a, b), planar2.prove_segments(a, b)
    largest_batch.clear()
    planar2.chunk_size = 13
    planar2.robot.collision.chunk_size = CHUNK
    chunked = planar2.contains(x), planar2.segment_valid(a, b)
    assert max(largest_batch) <= 13
    # the proof places the points it cuts segments at as it goes (pinocchio, one configuration
    # at a time): its segments come in chunks, its points are not counted
    chunked += (planar2.prove_segments(a, b),)
    for w, c in zip(whole, chunked, strict=True):
        np.testing.assert_array_equal(c, w)
    assert not whole[1].all() and whole[1].any()


def test_polygon_queries_chunked_equal_whole() -> None:
    domain = load_domain("non_convex")
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, size=(5000, 2))
    a, b = x[:2500], x[2500:]
    whole = domain.contains(x), domain.segment_valid(a, b)
    domain.chunk_size = CHUNK
    np.testing.assert_array_equal(domain.contains(x), whole[0])
    np.testing.assert_array_equal(domain.segment_valid(a, b), whole[1])


def test_roadmap_checks_each_edge_once_with_the_same_distances(planar2) -> None:
    calls: list[int] = []
    check = planar2.segment_valid

    def counting(a, b):
        calls.append(len(a))
        return check(a, b)

    planar2.segment_valid = counting
    goal = planar2.sample_interior(1, np.random.default_rng(3))[0]
    graph = FreeSpaceGraph(planar2, goal, np.random.default_rng(4), pool_size=400, neighbours=8)
    # every directed k-NN edge, checked on its own: the graph before deduplication
    nodes = graph.nodes
    dist, idx = graph._tree.query(nodes, k=9)
    i, j = np.repeat(np.arange(len(nodes)), 8), idx[:, 1:].ravel()
    ok = check(nodes[i], nodes[j])
    from scipy.sparse import csr_matrix

    full = csr_matrix((dist[:, 1:].ravel()[ok], (i[ok], j[ok])), shape=(len(nodes),) * 2)
    expected = dijkstra(full, directed=False, indices=[0], min_only=True)
    np.testing.assert_allclose(graph.distance_from([0]), expected, rtol=0, atol=1e-12)
    assert calls[0] < len(i)  # mutual neighbours share one check


def test_chunk_helpers() -> None:
    assert [(s.start, s.stop) for s in chunk_slices(10, 4)] == [(0, 4), (4, 8), (8, 10)]
    groups = list(weighted_groups(np.array([3, 3, 9, 1, 1, 1]), 6))
    assert [(s.start, s.stop) for s in groups] == [(0, 2), (2, 3), (3, 6)]
    owner, place = ragged_ranges(np.array([2, 0, 3]))
    assert owner.tolist() == [0, 0, 2, 2, 2] and place.tolist() == [0, 1, 0, 1, 2]
    with pytest.raises(InputError, match="chunk size"):
        list(chunk_slices(10, 0))
