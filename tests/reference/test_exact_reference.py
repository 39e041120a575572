import numpy as np
import pytest

import cspace_geodesic as cg

GOAL = np.array([-0.5, 0.5])


def test_convex_is_euclidean(domains, rng):
    ref = cg.ExactPolygonReference(domains["convex"], GOAL)
    x = domains["convex"].sample_interior(500, rng)
    d, g = ref(x)
    np.testing.assert_allclose(d, np.linalg.norm(x - GOAL, axis=1), atol=1e-12)
    np.testing.assert_allclose(g, (x - GOAL) / d[:, None], atol=1e-12)


def test_around_the_wall_by_hand(domains):
    ref = cg.ExactPolygonReference(domains["non_convex"], GOAL)
    d, g = ref(np.array([[0.5, 0.5], [-0.5, -0.9]]))
    # over the corners (-0.1, -0.6) and (0.1, -0.6)
    assert d[0] == pytest.approx(2 * np.hypot(0.4, 1.1) + 0.2, abs=1e-12)
    np.testing.assert_allclose(g[0], np.array([0.4, 1.1]) / np.hypot(0.4, 1.1), atol=1e-12)
    assert d[1] == pytest.approx(1.4, abs=1e-12)  # visible: straight down


def test_around_the_hole_by_hand(domains):
    ref = cg.ExactPolygonReference(domains["non_simply_connected"], np.array([-0.7, 0.0]))
    d, _ = ref(np.array([[0.7, 0.0]]))
    assert d[0] == pytest.approx(2 * 0.5 + 0.8, abs=1e-12)


@pytest.mark.parametrize("name", ["non_convex", "non_simply_connected"])
def test_gradient_is_unit_and_matches_finite_differences(domains, rng, name):
    d = domains[name]
    ref = cg.ExactPolygonReference(d, GOAL)
    x = d.sample_interior(300, rng)
    h = 1e-6
    x = x[d.contains(x + h) & d.contains(x - h) & d.contains(x + [h, -h]) & d.contains(x - [h, -h])]
    _, g = ref(x)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-12)
    fd = np.stack([(ref(x + e)[0] - ref(x - e)[0]) / (2 * h)
                   for e in (np.array([h, 0]), np.array([0, h]))], axis=1)
    close = np.linalg.norm(fd - g, axis=1) < 1e-4
    assert close.mean() > 0.98  # the rest straddle the shadow line where d has a kink


@pytest.mark.parametrize("name", ["non_convex", "non_simply_connected"])
def test_agrees_with_fast_marching(domains, rng, name):
    d = domains[name]
    ref = cg.ExactPolygonReference(d, GOAL)
    grid = cg.fmm_distance(d, GOAL, cells_per_axis=401)
    x = d.sample_interior(3000, rng)
    fmm = grid(x)
    ok = np.isfinite(fmm)  # cells touching the wall are masked
    assert ok.mean() > 0.99
    err = np.abs(fmm[ok] - ref(x[ok])[0])
    assert err.mean() < 4e-3
    assert err.max() < 1e-2


def test_vectorised_over_thousands(domains, rng):
    ref = cg.ExactPolygonReference(domains["non_simply_connected"], GOAL)
    x = domains["non_simply_connected"].sample_interior(10_000, rng)
    d, g = ref(x)
    assert d.shape == (10_000,) and g.shape == (10_000, 2) and np.all(np.isfinite(d))


def test_bad_goal_and_queries(domains):
    with pytest.raises(cg.InputError, match="outside the domain"):
        cg.ExactPolygonReference(domains["non_convex"], np.array([0.0, 0.5]))
    ref = cg.ExactPolygonReference(domains["non_convex"], GOAL)
    with pytest.raises(cg.InputError, match="outside the domain"):
        ref(np.array([[0.0, 0.5]]))
    with pytest.raises(cg.InputError, match=r"shape \[N, 2\]"):
        ref(np.zeros((3, 3)))
