"""Where descent steps land: the joint-limit projection and the sliding mode."""

import numpy as np
import pytest
from robot_fixtures import planar2_run, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.planning.steps import next_step, slide_steps


def test_projection_keeps_steps_in_the_limits():
    dom = robot_domain("planar2")
    low, high = dom.bounds
    q = np.array([[3.1, 0.0], [0.0, -2.55]])
    q_next = q + np.array([[0.2, 0.0], [0.0, -0.2]])
    out = next_step(dom, q, q_next, DescentConfig(), low, high)
    np.testing.assert_allclose(out, [[high[0], 0.0], [0.0, low[1]]])
    np.testing.assert_array_equal(next_step(dom, q, q_next, DescentConfig(project_limits=False),
                                            low, high), q_next)


def test_slide_removes_the_step_into_the_obstacle():
    dom = robot_domain("planar2")
    bank_rng = np.random.default_rng(0)
    points, normals, on_limits, _ = dom.boundary_from(dom.sample_interior(200, bank_rng),
                                                      bank_rng)
    q, n = points[~on_limits][:40], normals[~on_limits][:40]
    q_next = q - 0.05 * n  # straight into the obstacle
    assert not dom.contains(q_next).any()
    out = slide_steps(dom, q, q_next)
    _, grad = dom.robot.collision.clearance_gradient(q)
    unit = grad / np.linalg.norm(grad, axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", out - q, unit) >= -1e-9)  # nothing left against n
    free = dom.sample_interior(5, bank_rng)
    np.testing.assert_array_equal(slide_steps(dom, free, free + 1e-4), free + 1e-4)
    with pytest.raises(InputError, match="sliding descent needs a robot"):
        slide_steps(load_domain("convex"), np.zeros((1, 2)), np.full((1, 2), 5.0))


def test_sliding_mode_batch_equals_sequential():
    field = planar2_run().field
    starts = field.domain.sample_interior(8, np.random.default_rng(3))
    planner = NeuralPlanner(field, DescentConfig(slide=True))
    seq = [planner.plan(s) for s in starts]
    bat = planner.plan_batch(starts)
    for a, b in zip(seq, bat, strict=True):
        assert (a.success, a.failure, a.steps) == (b.success, b.failure, b.steps)
        np.testing.assert_allclose(a.path, b.path, atol=1e-9)
