"""Two-level certification: the covering spheres' bounds are lower bounds of FCL's distances,
and ``in_collision`` and the segment proof give the same answers with and without them."""

import numpy as np
import pytest
from robot_fixtures import ROBOT_NAMES, ROBOTS_DIR, robot_domain

import cspace_geodesic.robot.collision as collision_module
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import certify_segments
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.robot.link_spheres import ShapeSpheres, shape_spheres
from cspace_geodesic.robot.segment_proof import prove_segments_free
from cspace_geodesic.robot.sphere_checker import ScenePrimitive, SphereChecker


def _near(dom, n, seed):
    """Random configurations and configurations within 3e-4 rad of the C-space boundary."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(dom.bounds[0], dom.bounds[1], size=(n, dom.dim))
    p, nrm = dom.sample_boundary(n // 4, rng)
    near = np.concatenate([p, p - 3e-4 * nrm, p + 3e-4 * nrm])
    return np.concatenate([q, near[dom.robot.within_limits(near)]]), rng


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_sphere_bounds_are_below_fcl_and_dense_equals_sparse(name):
    dom = robot_domain(name)
    col = dom.robot.collision
    q, _ = _near(dom, 200, 3)
    poses = col.object_poses(q)
    first, other = col.checked_pairs()
    config = np.repeat(np.arange(len(q)), len(first))
    pair = np.tile(np.arange(len(first)), len(q))
    bound = col.sphere_lower_bounds(poses, config, pair)
    exact = col.pair_distances(q, config, pair)
    assert np.all(bound <= exact + 1e-9)
    assert np.mean(bound > 0) > 0.3  # they decide pairs
    dense = col.spheres.lower_bounds(poses).numpy().reshape(-1)
    np.testing.assert_allclose(dense, bound, atol=1e-12)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_in_collision_is_the_same_with_both_levels(name):
    dom = robot_domain(name)
    col = dom.robot.collision
    q, _ = _near(dom, 3000, 5)
    with col.levels(False):
        old = col.in_collision(q)
    assert np.array_equal(col.in_collision(q), old)
    assert 0 < old.sum() < len(q)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_segment_proof_is_the_same_with_both_levels(name):
    dom = robot_domain(name)
    col = dom.robot.collision
    q, rng = _near(dom, 200, 7)
    q = q[dom.contains(q)]
    step = rng.normal(size=q.shape)
    b = np.clip(q + 0.08 * step / np.linalg.norm(step, axis=1, keepdims=True), *dom.bounds)
    with col.levels(False):
        old = prove_segments_free(col, q, b)
    new = prove_segments_free(col, q, b)
    assert np.array_equal(new.free, old.free)
    assert 0 < old.free.sum() < len(q)
    assert new.distances <= old.distances


def test_primitive_distances_are_exact():
    sphere = [ShapeSpheres(np.zeros((1, 3)), np.array([0.1]), ())]
    scene = [ScenePrimitive("box", (0.2, 0.4, 0.6), np.eye(4)),
             ScenePrimitive("sphere", (0.3,), np.eye(4)),
             ScenePrimitive("cylinder", (0.2, 1.0), np.eye(4))]
    checker = SphereChecker(sphere, moving=[0], pairs=np.zeros((0, 2)), scene=scene)
    poses = np.tile(np.eye(4), (3, 1, 1, 1))
    poses[0, 0, :3, 3] = [1.0, 0.0, 0.0]  # beside each shape
    poses[1, 0, :3, 3] = [1.0, 1.0, 1.0]  # off a box corner, a cylinder rim
    poses[2, 0, :3, 3] = [0.0, 0.0, 0.05]  # inside all three
    _, gap = checker.gaps(poses)
    expect = [[0.9 - 0.1, 0.7 - 0.1, 0.8 - 0.1],
              [np.linalg.norm([0.9, 0.8, 0.7]) - 0.1, np.sqrt(3) - 0.4,
               np.hypot(np.sqrt(2) - 0.2, 0.5) - 0.1],
              [-0.1 - 0.1, -0.25 - 0.1, -0.2 - 0.1]]
    np.testing.assert_allclose(gap[:, 0].numpy(), expect, atol=1e-12)
    sparse = checker.pair_gaps(poses, np.repeat(np.arange(3), 3), np.zeros(9, dtype=int),
                               np.tile(~np.arange(3), 3))
    np.testing.assert_allclose(sparse.numpy(), np.reshape(expect, -1), atol=1e-12)
    with pytest.raises(InputError, match="object poses"):
        checker.gaps(np.zeros((2, 3, 4, 4)))


def test_loading_refuses_spheres_that_do_not_contain_their_shape(monkeypatch):
    def shrunk(shape, params, mesh=None, count=8, cache_dir=None):
        sp = shape_spheres(shape, params, mesh, count)
        return ShapeSpheres(sp.centers, 0.95 * sp.radii, sp.cut)

    monkeypatch.setattr(collision_module, "cached_shape_spheres", shrunk)
    with pytest.raises(InputError, match="covering spheres do not contain"):
        CSpaceDomain.from_toml(ROBOTS_DIR / "panda.toml")


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_certification_is_the_same_with_both_levels(name):
    dom = robot_domain(name)
    col = dom.robot.collision
    q, rng = _near(dom, 300, 11)
    q = q[dom.contains(q)]
    step = rng.normal(size=q.shape)
    b = np.clip(q + rng.uniform(0.01, 0.1, (len(q), 1)) * step
                / np.linalg.norm(step, axis=1, keepdims=True), *dom.bounds)
    b[::7] = rng.uniform(dom.bounds[0], dom.bounds[1], size=b[::7].shape)  # long ones too
    with col.levels(False):
        old = certify_segments(dom, q, b, subdivision=4, prove=True)
    assert col.two_level
    new = certify_segments(dom, q, b, subdivision=4, prove=True)
    assert np.array_equal(new, old)
    assert new.any() and not new.all()
    assert np.all(certify_segments(dom, q[new], b[new], subdivision=16))


def test_levels_restores_the_previous_setting_even_on_error():
    col = robot_domain("planar2").robot.collision
    with pytest.raises(RuntimeError), col.levels(False):
        assert not col.two_level
        with col.levels(True):
            assert col.two_level
        assert not col.two_level
        raise RuntimeError("inside")
    assert col.two_level
