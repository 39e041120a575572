"""The bounding-sphere broad phase: bounds contain their shapes; coal's answers (pinocchio
placements) equal an independent FCL check (pytorch-kinematics placements)."""

import numpy as np
import pytest
from robot_fixtures import ROBOT_NAMES, robot_domain

from cspace_geodesic.evaluation.fcl_reference import (
    fcl_broadphase_in_collision,
    fcl_module,
    placed,
    referee,
)
from cspace_geodesic.robot.broad_phase import MARGIN, SphereFilter, bounding_box, bounding_sphere


class _Mesh:
    def __init__(self, vertices):
        self.vertices = vertices


def test_bounds_contain_their_shapes():
    rng = np.random.default_rng(0)
    verts = rng.normal(size=(200, 3)) * [0.1, 0.3, 0.05] + [0.2, -0.1, 0.4]
    for shape, params, mesh, pts in [
            ("box", (0.2, 0.4, 0.6), None, rng.uniform(-1, 1, (500, 3)) * [0.1, 0.2, 0.3]),
            ("sphere", (0.3,), None, rng.normal(size=(500, 3))),
            ("cylinder", (0.1, 0.5), None, None), ("mesh", (1.0,), _Mesh(verts), verts)]:
        if shape == "sphere":
            pts = 0.3 * pts / np.linalg.norm(pts, axis=1, keepdims=True)
        if shape == "cylinder":
            a = rng.uniform(0, 2 * np.pi, 500)
            pts = np.stack([0.1 * np.cos(a), 0.1 * np.sin(a), rng.choice([-0.25, 0.25], 500)], 1)
        c, r = bounding_sphere(shape, params, mesh)
        assert np.all(np.linalg.norm(pts - c, axis=1) <= r + 1e-12), shape
        bc, half = bounding_box(shape, params, mesh)
        assert np.all(np.abs(pts - bc) <= half + 1e-12), shape


def test_filter_finds_overlaps_and_skips_far_pairs():
    poses = np.tile(np.eye(4), (2, 2, 1, 1))
    poses[1, 1, :3, 3] = [5.0, 0.0, 0.0]  # second sphere far away in configuration 1
    box = np.eye(4)
    box[:3, 3] = [0.0, 0.0, -0.6]
    f = SphereFilter(np.zeros((2, 3)), [0.5, 0.5], moving=[0, 1], pairs=[[0, 1]],
                     box_poses=[box], box_centers=[np.zeros(3)], box_halves=[[1.0, 1.0, 0.1]])
    cand = f.candidates(poses)
    assert cand.self_pairs[:, 0].tolist() == [True, False]
    assert cand.scene[0].all() and cand.scene[1].tolist() == [[True], [False]]
    poses[0, :, :3, 3] = [0.0, 0.0, MARGIN / 2]  # a gap of MARGIN / 2 above the slab's top
    assert f.candidates(poses).scene[0].all()
    poses[0, :, :3, 3] = [0.0, 0.0, 3 * MARGIN]  # beyond both bounds' margins
    assert not f.candidates(poses).scene[0].any()


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_filtered_check_equals_testing_every_pair(name):
    dom = robot_domain(name)
    col = dom.robot.collision
    rng = np.random.default_rng(5)
    q = rng.uniform(dom.bounds[0], dom.bounds[1], size=(600, dom.dim))
    p, n = dom.sample_boundary(150, rng)  # free within 1e-4 rad of a collision or on a face
    near = np.concatenate([p, p - 3e-4 * n, p + 3e-4 * n])
    near = near[dom.robot.within_limits(near)]
    first, other = col.checked_pairs()
    for batch in (q, near):
        coal_hit, fcl_hit = col.in_collision(batch), fcl_broadphase_in_collision(col, batch)
        # FCL tests mesh surfaces; coal holds closed convex meshes as solids: it may find a
        # collision FCL misses, never the other way, and only where one shape of a pair it
        # finds colliding lies inside the other (trimesh's containment test decides)
        assert not np.any(fcl_hit & ~coal_hit)
        for n in np.flatnonzero(coal_hit & ~fcl_hit):
            pairs = col.pinocchio.colliding_pairs(batch[n])
            assert any(referee(col, batch[n], int(first[p]), int(other[p]), 100)["contained"]
                       for p in pairs), (name, batch[n])
    hits = col.in_collision(near)
    assert 0 < hits.mean() < 1


def test_skipped_pairs_do_not_collide():
    col = robot_domain("panda").robot.collision
    q = np.random.default_rng(6).uniform(*robot_domain("panda").bounds, size=(40, 7))
    poses = col.object_poses(q)
    cand = col._filter.candidates(poses)
    skipped = 0
    fcl = fcl_module()
    for n in range(len(q)):
        g = placed(col, q[n])
        for p, (i, j) in enumerate(col.self_pairs):
            if not cand.self_pairs[n, p]:
                skipped += 1
                assert not fcl.collide(g.robot[i][1], g.robot[j][1], fcl.CollisionRequest(),
                                       fcl.CollisionResult())
    assert skipped > 0
