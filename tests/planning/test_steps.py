"""How long descent steps are and where they land: the straight-stretch cap, the joint-limit
projection and the sliding mode."""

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
    """The same plans alone and in a batch of 8, up to float rounding. Sliding runs along an
    obstacle's face at almost zero clearance, where a 1e-16 difference between batch sizes
    (the field's matrix products) can decide whether a step's end touches the face: measured,
    paths then part by up to 6e-6 rad (tolerance 1e-4), with the same outcome and steps."""
    field = planar2_run().field
    starts = field.domain.sample_interior(8, np.random.default_rng(3))
    planner = NeuralPlanner(field, DescentConfig(slide=True))
    seq = [planner.plan(s) for s in starts]
    bat = planner.plan_batch(starts)
    for a, b in zip(seq, bat, strict=True):
        assert (a.success, a.failure, a.steps) == (b.success, b.failure, b.steps)
        np.testing.assert_allclose(a.path, b.path, atol=1e-4)


def test_steps_grow_on_straight_stretches_and_shrink_where_the_descent_turns():
    """The cap doubles from ``step`` up to ``straight_step`` while successive directions
    agree within ``straight_angle``; ``straight_step = step`` is the fixed cap; a turn of
    more than the angle is never followed by a step longer than ``step``."""
    field = planar2_run().field
    starts = field.domain.sample_interior(20, np.random.default_rng(4))
    fixed = DescentConfig(straight_step=0.05)
    default = DescentConfig()
    assert default.straight_step > default.step == fixed.step
    for config in (fixed, default):
        for plan in NeuralPlanner(field, config).plan_batch(starts):
            steps = np.diff(plan.path[:plan.steps + 1], axis=0)
            length = np.linalg.norm(steps, axis=1)
            assert np.all(length <= max(config.step, config.straight_step) + 1e-12)
            unit = steps / np.maximum(length, 1e-300)[:, None]
            turned = np.einsum("ij,ij->i", unit[1:], unit[:-1]) < np.cos(np.radians(10))
            # a step after a sharp turn of its own direction (the gradient's, up to the limit
            # projection) is capped at ``step``
            assert np.all(length[1:][turned] <= config.step + 1e-12)
    lengths = [np.linalg.norm(np.diff(p.path, axis=0), axis=1).max()
               for p in NeuralPlanner(field, default).plan_batch(starts)]
    assert max(lengths) > 2 * default.step  # long steps taken somewhere
    seq = NeuralPlanner(field, fixed).plan(starts[0])
    assert seq.steps > NeuralPlanner(field, default).plan(starts[0]).steps or seq.steps < 5
