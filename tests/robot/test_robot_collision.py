import json

import numpy as np
import pytest
from robot_fixtures import ROBOT_NAMES, ROBOTS_DIR, robot_domain

from cspace_geodesic.evaluation.fcl_reference import (
    brute_force_distance,
    brute_force_pairs,
    naive_in_collision,
    referee,
)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_batched_matches_brute_force_per_pair(name):
    """The coal backend (placed by pinocchio) against python-fcl placed by pytorch-kinematics
    (evaluation/fcl_reference.py), pair by pair: they differ only where a shape lies
    inside a closed mesh, which python-fcl misses. Shown to fail (2026-12-23) with the backend
    placing the robot 0.01 rad off in every joint (``PinocchioScene.collides`` patched):
    planar2 and the panda fail, the UR5's 60 samples do not catch that offset."""
    col = robot_domain(name).robot.collision
    rng = np.random.default_rng(2)
    lim = robot_domain(name).bounds
    q = rng.uniform(lim[0], lim[1], size=(60, lim.shape[1]))
    batched = col.in_collision(q)
    brute = np.array([bool(brute_force_pairs(col, x)) for x in q])
    # python-fcl tests meshes by their surfaces: it may only miss a shape wholly inside a closed
    # mesh, and each such case must be one (trimesh's containment test, the referee)
    first, other = col.checked_pairs()
    for n in np.flatnonzero(batched != brute).tolist():
        assert batched[n] and not brute[n], q[n]
        pairs = col.pinocchio.colliding_pairs(q[n]).tolist()
        assert any(referee(col, q[n], int(first[p]), int(other[p]), samples=0)["contained"]
                   for p in pairs), (q[n], pairs)
    assert (batched != brute).mean() < 0.1
    np.testing.assert_array_equal(naive_in_collision(col, q[:20]), brute[:20])
    assert 0 < batched.mean() < 1  # the sample saw both cases


def test_srdf_disabled_pairs_are_skipped():
    col = robot_domain("panda").robot.collision
    disabled = {tuple(sorted(p)) for p in col.disabled}
    checked = {tuple(sorted((col.links[col._owner[i]], col.links[col._owner[j]])))
               for i, j in col.self_pairs}
    assert not checked & disabled
    rng = np.random.default_rng(3)
    lim = robot_domain("panda").bounds
    witnessed = 0
    for q in rng.uniform(lim[0], lim[1], size=(80, 7)):
        with_all = brute_force_pairs(col, q, include_disabled=True)
        default = brute_force_pairs(col, q)
        only_disabled = {tuple(sorted(p)) for p in with_all - default}
        assert only_disabled <= disabled
        if only_disabled and not default:
            witnessed += 1
            assert not col.in_collision(q[None])[0]  # would collide if the pair were checked
    assert witnessed > 0


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_clearance_witnesses(name):
    dom = robot_domain(name)
    col = dom.robot.collision
    q = dom.sample_interior(8, np.random.default_rng(4))
    c = col.clearance(q)
    assert c.distance.shape == (8,) and c.point_link.shape == (8, 3)
    assert np.all(c.distance > 0)
    np.testing.assert_allclose(np.linalg.norm(c.point_link - c.point_other, axis=1), c.distance,
                               atol=1e-6)
    brute = np.array([brute_force_distance(col, x) for x in q])
    np.testing.assert_allclose(c.distance, brute, atol=1e-6)
    names = set(col.links) | {o.name for o in col.obstacles}
    assert set(c.link) <= set(col.links) and set(c.other) <= names
    json.dumps([str(v) for v in c.other])


def test_colliding_configuration_reports_pair():
    robot = robot_domain("planar2").robot
    q = np.array([0.45, 0.2])  # link2 through the box
    assert robot.collision.in_collision(q[None])[0]
    assert ("link2", "box") in robot.collision.colliding_pairs(q)
    assert robot.collision.clearance(q[None]).distance[0] == 0.0
    assert "link 'link2' collides with obstacle 'box'" in robot.why_not_free(q)


def test_a_sphere_inside_a_convex_link_mesh_collides():
    """issue 27's case: a 2 cm sphere wholly inside ``panda_link1``'s closed convex collision
    mesh (5.5 cm from its surface) is a collision: coal holds the mesh as a solid (FCL, testing
    surfaces, reads it as free), and the error names the pair."""
    from cspace_geodesic.core.errors import InputError
    from cspace_geodesic.robot.arm import Robot
    from cspace_geodesic.robot.description import (
        load_robot_description,
        robot_description_from_mapping,
    )

    base = load_robot_description(ROBOTS_DIR / "panda.toml")
    mapping = base.to_mapping()
    inner = {"name": "inner", "type": "sphere", "radius": 0.02,
             "position": [0.02629, -0.01476, 0.26126]}  # link1's centroid at the goal
    mapping["scene"]["obstacles"].append(inner)
    with pytest.raises(InputError, match="link 'panda_link1' collides with obstacle 'inner'"):
        Robot(robot_description_from_mapping(mapping, base.base_dir, "inner-sphere"))
    mapping["scene"]["obstacles"][-1] = {**inner, "position": [1.5, 1.5, 1.5]}
    robot = Robot(robot_description_from_mapping(mapping, base.base_dir, "sphere-away"))
    assert robot.why_not_free(robot.goal) is None  # the same sphere away from the arm: free


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_parallel_batch_answers_as_the_loop(name):
    """``in_collision`` with two threads (one pinocchio ``computeCollisionsInParallel`` call
    over a geometry pool, coal's AABB tree as the broad phase) gives the per-configuration
    loop's answers (coal's naive broad phase): the same pairs and requests, whatever the
    thread count. Near-boundary configurations included: each random one walked 0-1 rad toward
    another."""
    scene = robot_domain(name).robot.collision.pinocchio
    lim = robot_domain(name).bounds
    rng = np.random.default_rng(5)
    a, b = (rng.uniform(lim[0], lim[1], size=(400, lim.shape[1])) for _ in range(2))
    q = np.concatenate([a, a + rng.uniform(0, 1, size=(400, 1)) * (b - a) / np.linalg.norm(
        b - a, axis=1, keepdims=True)])
    loop = scene.in_collision(q, threads=1)
    assert 0.05 < loop.mean() < 0.95  # both cases seen
    np.testing.assert_array_equal(scene.in_collision(q, threads=2), loop)
    np.testing.assert_array_equal(scene.in_collision(q[:3], threads=2), loop[:3])  # small batch


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_object_poses_are_pinocchio_geometry_placements(name):
    """``object_poses`` (the placements of the joints that carry objects, each object's fixed
    offset applied for all configurations at once) equals pinocchio's own geometry placements
    (``updateGeometryPlacements``) object by object."""
    import pinocchio as pin

    scene = robot_domain(name).robot.collision.pinocchio
    lim = robot_domain(name).bounds
    q = np.random.default_rng(6).uniform(lim[0], lim[1], size=(5, lim.shape[1]))
    poses = scene.object_poses(q)
    assert poses.shape == (5, scene.n_objects, 4, 4)
    data, geometry_data = scene.model.createData(), pin.GeometryData(scene.geometry)
    for n, row in enumerate(q):
        pin.updateGeometryPlacements(scene.model, data, scene.geometry, geometry_data,
                                     scene.pin_configuration(row))
        for m in range(scene.n_objects):
            np.testing.assert_allclose(poses[n, m], geometry_data.oMg[m].homogeneous,
                                       atol=1e-12)
