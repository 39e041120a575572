"""Covering spheres of collision shapes: they contain every shape, and the check catches a set
that does not."""

import numpy as np
import pytest
import trimesh
from robot_fixtures import ROBOT_NAMES, robot_domain

from cspace_geodesic.core.cache import default_cache_dir
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.link_spheres import (
    DEFAULT_SPHERES,
    ShapeSpheres,
    cached_shape_spheres,
    check_containment,
    shape_spheres,
    triangle_pieces,
)
from cspace_geodesic.robot.scene import load_mesh


def _robot_shapes(name):
    for s in robot_domain(name).robot.model.shapes:
        yield s, (load_mesh(s.mesh_file, s.params, "test") if s.shape == "mesh" else None)


def _inside(points, spheres):
    d = np.linalg.norm(points[:, None, :] - spheres.centers[None], axis=2)
    return (d <= spheres.radii).any(axis=1)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_every_robot_shape_is_contained(name):
    rng = np.random.default_rng(0)
    for s, mesh in _robot_shapes(name):
        sp = cached_shape_spheres(s.shape, s.params, mesh, DEFAULT_SPHERES, default_cache_dir())
        assert check_containment(s.shape, s.params, sp, mesh), (s.link, s.shape)
        # independently of the pieces: points sampled on the surface (and the vertices)
        if mesh is not None:
            pts, _ = trimesh.sample.sample_surface(mesh, 3000, seed=0)
            pts = np.concatenate([pts, mesh.vertices])
        else:
            pts = _primitive_points(s.shape, s.params, rng)
        assert _inside(pts, sp).all(), (s.link, s.shape)


def _primitive_points(shape, params, rng, n=3000):
    u = rng.uniform(-1, 1, size=(n, 3))
    if shape == "box":
        u[np.arange(n), rng.integers(0, 3, n)] = rng.choice([-1.0, 1.0], n)  # on the faces
        return 0.5 * u * np.asarray(params)
    if shape == "sphere":
        return params[0] * u / np.linalg.norm(u, axis=1, keepdims=True)
    a = rng.uniform(0, 2 * np.pi, n)
    return np.stack([params[0] * np.cos(a), params[0] * np.sin(a),
                     0.5 * params[1] * u[:, 2]], axis=1)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_check_catches_a_shrunk_sphere(name):
    for s, mesh in _robot_shapes(name):
        sp = cached_shape_spheres(s.shape, s.params, mesh, DEFAULT_SPHERES, default_cache_dir())
        k = int(np.argmax(sp.radii))
        radii = sp.radii.copy()
        radii[k] *= 0.9
        shrunk = ShapeSpheres(sp.centers, radii, sp.cut)
        assert not check_containment(s.shape, s.params, shrunk, mesh), (s.link, s.shape)
        moved = ShapeSpheres(sp.centers + [0.0, 0.0, 0.2 * sp.radii.max()], sp.radii, sp.cut)
        assert not check_containment(s.shape, s.params, moved, mesh), (s.link, s.shape)


def test_primitives_and_their_checks():
    for shape, params in [("box", (0.5, 0.1, 0.1)), ("box", (0.2, 0.2, 0.2)),
                          ("cylinder", (0.05, 0.6)), ("sphere", (0.3,))]:
        sp = shape_spheres(shape, params)
        assert check_containment(shape, params, sp)
        assert _inside(_primitive_points(shape, params, np.random.default_rng(1)), sp).all()
        shrunk = ShapeSpheres(sp.centers, sp.radii - 1e-4, sp.cut)
        assert not check_containment(shape, params, shrunk), (shape, params)
    assert len(shape_spheres("box", (0.5, 0.1, 0.1)).radii) == 5  # near cubes
    assert len(shape_spheres("cylinder", (0.05, 0.6)).radii) == 8  # at most the count
    with pytest.raises(InputError, match="sphere count"):
        shape_spheres("box", (1.0, 1.0, 1.0), count=0)
    with pytest.raises(InputError, match="shape 'cone'"):
        shape_spheres("cone", (1.0,))


def test_triangle_pieces_tile_the_triangle():
    tri = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.2, 0.7, 0.1]]])
    pieces = triangle_pieces(tri, 0.13)
    def area(t):
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    assert area(pieces).sum() == pytest.approx(area(tri)[0], rel=1e-12)
    assert np.all(area(pieces) > 0) and len(pieces) == 9 ** 2  # longest edge 1.068 / 0.13
    edges = np.linalg.norm(pieces - np.roll(pieces, 1, axis=1), axis=2)
    assert edges.max() <= 0.13


def test_cache_returns_the_same_spheres_and_rebuilds_a_bad_file(tmp_path):
    mesh = trimesh.creation.capsule(height=0.3, radius=0.05)
    first = cached_shape_spheres("mesh", (1.0,), mesh, 6, tmp_path)
    files = list((tmp_path / "link_spheres").glob("*.npz"))
    assert len(files) == 1
    again = cached_shape_spheres("mesh", (1.0,), mesh, 6, tmp_path)
    assert np.array_equal(first.centers, again.centers) and first.cut == again.cut
    np.savez(files[0], centers=first.centers, radii=0.5 * first.radii, cut=np.asarray(first.cut))
    rebuilt = cached_shape_spheres("mesh", (1.0,), mesh, 6, tmp_path)
    assert np.array_equal(rebuilt.radii, first.radii)
