import json

import numpy as np
import pytest
from robot_fixtures import ROBOT_NAMES, robot_domain

import cspace_geodesic as cg
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.loading import domain_from_metadata


def fd_clearance_gradient(col, q, h=1e-6):
    eye = np.eye(len(q)) * h
    plus = col.clearance(q[None] + eye).distance
    minus = col.clearance(q[None] - eye).distance
    return (plus - minus) / (2 * h)


@pytest.fixture(scope="module")
def planar_boundary():
    dom = robot_domain("planar2")
    p, n = dom.sample_boundary(400, np.random.default_rng(5))
    return dom, p, n, dom.last_boundary_on_limits.copy()


def test_planar_boundary_points_lie_on_the_boundary(planar_boundary):
    dom, p, n, on_limits = planar_boundary
    assert p.shape == n.shape == (400, 2)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert dom.contains(p).all()
    assert 0.1 < on_limits.mean() < 0.9  # both kinds occur
    obs = ~on_limits
    assert not dom.contains(p[obs] - 1e-3 * n[obs]).any()  # a step against the normal collides
    assert dom.contains(p + 1e-3 * n).mean() > 0.97  # a step along it stays free
    low, high = dom.bounds
    lim_p, lim_n = p[on_limits], n[on_limits]
    on_face = np.isclose(lim_p, low) | np.isclose(lim_p, high)
    assert on_face.any(axis=1).all()
    assert np.all(np.abs(lim_n).max(axis=1) == 1.0)  # axis normals
    assert not dom.robot.within_limits(lim_p - 1e-6 * lim_n).any()


def test_planar_normals_agree_with_finite_differences(planar_boundary):
    dom, p, n, on_limits = planar_boundary
    col = dom.robot.collision
    cos = []
    for q, nrm in zip(p[~on_limits][:120], n[~on_limits][:120], strict=False):
        fd = fd_clearance_gradient(col, q)
        cos.append(fd @ nrm / np.linalg.norm(fd))
    cos = np.array(cos)
    assert len(cos) >= 60
    assert np.mean(cos > 0.99) >= 0.95, np.sort(cos)[:10]


@pytest.mark.parametrize("name, agree", [("panda", 12 / 12), ("ur5", 12 / 14)])
def test_arm_boundary_samples_and_normals(name, agree):
    """Obstacle-side normals against central finite differences of the FCL clearance, on these
    40 seeded samples: measured cos > 0.99 for 12 of 12 (panda) and 12 of 14 (ur5, the other two
    at 0.95, where the closest pair of features changes within the difference step); the
    benchmark's larger sample (docs/robots-and-scenes.md) has 100 % and 99 %. Allowed: one
    point fewer than measured, and none below cos 0.9."""
    dom = robot_domain(name)
    p, n = dom.sample_boundary(40, np.random.default_rng(6))
    assert p.shape == n.shape == (40, dom.dim)
    assert dom.contains(p).all()
    obs = ~dom.last_boundary_on_limits
    assert obs.sum() >= 10
    assert not dom.contains(p[obs] - 1e-3 * n[obs]).any()
    cos = np.array([fd_clearance_gradient(dom.robot.collision, q) @ m
                    / np.linalg.norm(fd_clearance_gradient(dom.robot.collision, q))
                    for q, m in zip(p[obs], n[obs], strict=True)])
    assert np.mean(cos > 0.99) >= agree - 1 / len(cos) - 1e-9, np.sort(cos)
    assert cos.min() > 0.9, np.sort(cos)


def test_segment_validity():
    dom = robot_domain("planar2")
    a = np.array([[2.4, -0.6], [2.4, -0.6], [0.0, -1.0]])
    b = np.array([[2.4, 0.6], [-0.5, 0.0], [0.0, -1.0]])
    np.testing.assert_array_equal(dom.segment_valid(a, b), [True, False, True])
    # the first invalid step is found even if both endpoints are free
    assert dom.contains(b[1:2])[0] and dom.contains(a[1:2])[0]
    with pytest.raises(InputError, match="shape"):
        dom.segment_valid(a, b[:, :1])


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_domain_interface_and_metadata_round_trip(name):
    dom = robot_domain(name)
    assert dom.dim == dom.robot.dof and dom.bounds.shape == (2, dom.dim)
    x = dom.sample_interior(30, np.random.default_rng(7))
    assert x.shape == (30, dom.dim) and dom.contains(x).all()
    assert dom.contains(dom.robot.goal[None])[0]
    meta = json.loads(json.dumps(dom.to_metadata()))
    assert meta["kind"] == "robot"
    again = domain_from_metadata(meta)
    assert isinstance(again, CSpaceDomain) and again.name == dom.name
    y = np.random.default_rng(8).uniform(dom.bounds[0], dom.bounds[1], size=(40, dom.dim))
    np.testing.assert_array_equal(again.contains(y), dom.contains(y))
    assert not dom.contains(dom.bounds[1:] + 0.1)[0]  # outside the limits


def test_load_domain_accepts_robot_toml():
    dom = cg.load_domain(robot_domain("planar2").config_path)
    assert isinstance(dom, CSpaceDomain) and dom.dim == 2
