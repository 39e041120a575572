"""The Bellman-consistency term: candidate steps, certified pools, targets against the exact
geodesic, and the term in a training run."""

import numpy as np
import pytest
import torch

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import sample_dataset
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.reference.exact_polygon import ExactPolygonReference
from cspace_geodesic.reference.fixed_field import FixedField
from cspace_geodesic.training.bellman import (
    StepPool,
    bellman_loss,
    bellman_targets,
    candidate_steps,
    step_length,
)
from cspace_geodesic.training.trainer import train_field

GOAL = np.array([-0.5, 0.5])


def test_candidate_steps_first_toward_goal_all_at_rho():
    rng = np.random.default_rng(0)
    anchors = rng.uniform(-1, 1, size=(50, 2))
    anchors[0] = GOAL + [0.01, 0.0]  # nearer than rho: the step ends at the goal
    steps = candidate_steps(anchors, GOAL, 0.1, 8, rng)
    assert steps.shape == (50, 8, 2)
    lengths = np.linalg.norm(steps - anchors[:, None], axis=2)
    np.testing.assert_allclose(lengths[1:], 0.1, rtol=1e-9)
    np.testing.assert_allclose(lengths[0, 1:], 0.1, rtol=1e-9)
    np.testing.assert_allclose(steps[0, 0], GOAL, atol=1e-12)
    toward = (steps[1:, 0] - anchors[1:]) @ np.eye(2)
    cosine = np.sum(toward * (GOAL - anchors[1:]), axis=1) / (
        np.linalg.norm(toward, axis=1) * np.linalg.norm(GOAL - anchors[1:], axis=1))
    np.testing.assert_allclose(cosine, 1.0, atol=1e-9)


def test_pool_certifies_steps_with_the_domain_and_rebuilds_the_same():
    domain = load_domain("non_simply_connected")
    pool = StepPool(domain, GOAL, 300, 8, 0.05, 100, 3, torch.device("cpu"))
    steps = pool.at(0)
    assert pool.at(99) is steps and pool.at(100) is not steps
    anchors, ends = steps.anchors.double().numpy(), steps.steps.double().numpy()
    free = domain.segment_valid(np.repeat(anchors, 8, axis=0), ends.reshape(-1, 2))
    np.testing.assert_array_equal(steps.free.numpy().ravel(), free)
    assert 0 < free.mean() < 1  # some steps cross the boundary
    again = StepPool(domain, GOAL, 300, 8, 0.05, 100, 3, torch.device("cpu")).at(0)
    torch.testing.assert_close(again.steps, steps.steps)
    assert step_length(domain, 0.05) == pytest.approx(0.05 * np.sqrt(8.0))


def test_targets_bound_the_geodesic_and_see_the_obstacles():
    """For the exact geodesic d*, the target is an upper bound of d*(x) (a free step and the
    rest of the way), tight up to the step's direction error; a target taken through a blocked
    step (where the stand-in answers 0 outside) would fall below d*. The Euclidean distance,
    which ignores the hole, is raised at anchors whose steps toward the goal are blocked."""
    domain = load_domain("non_simply_connected")
    reference = ExactPolygonReference(domain, GOAL)
    goal = torch.tensor(GOAL, dtype=torch.float32)
    steps = StepPool(domain, GOAL, 1000, 16, 0.02, 100, 0, torch.device("cpu")).at(0)
    exact = torch.as_tensor(reference(steps.anchors.double().numpy())[0], dtype=torch.float32)
    target, valid = bellman_targets(FixedField(reference), steps, goal)
    assert valid.float().mean() > 0.99
    gap = (target - exact)[valid]
    assert gap.min() > -1e-4
    rho = step_length(domain, 0.02)
    assert gap.mean() < 0.05 * rho
    euclid = torch.linalg.vector_norm(steps.anchors - goal, dim=1)
    e_target, _ = bellman_targets(FixedField(None), steps, goal)
    blocked = valid & ~steps.visible
    assert blocked.sum() > 50
    assert (e_target - euclid)[valid].min() > -1e-5  # d(x') >= |x' - g|: never below
    assert (e_target - euclid)[blocked].max() > 0.3 * rho  # in front of the hole
    # where x -> goal is free, the target is the Euclidean distance exactly
    torch.testing.assert_close(target[steps.visible], euclid[steps.visible])


def test_long_steps_aim_at_other_anchors_capped_at_reach():
    rng = np.random.default_rng(1)
    anchors = rng.uniform(-1, 1, size=(200, 2))
    steps = candidate_steps(anchors, GOAL, 0.05, 8, rng, reach=0.5)
    lengths = np.linalg.norm(steps - anchors[:, None], axis=2)
    assert steps.shape == (200, 8, 2)
    np.testing.assert_allclose(lengths[:, 0], np.minimum(0.05, np.linalg.norm(
        GOAL - anchors, axis=1)), rtol=1e-9)
    assert lengths[:, 1:].max() <= 0.5 + 1e-12 and np.median(lengths[:, 1:]) > 0.3


def test_no_target_no_loss():
    d = torch.tensor([1.0, 2.0], requires_grad=True)
    loss = bellman_loss(d, torch.zeros(2), torch.tensor([False, False]))
    assert float(loss.detach()) == 0.0
    loss.backward()
    assert d.grad is not None


def test_training_with_the_term_logs_it_and_resumes_the_same(tmp_path):
    """The term is trained on and logged; a run resumed from its checkpoint (iteration 40, in
    the second pool) rebuilds the pool and reaches the uninterrupted run's weights."""
    domain = load_domain("non_convex")
    reference = ExactPolygonReference(domain, GOAL)
    data = FixedData(sample_dataset(domain, reference, 20, np.random.default_rng(0)))
    config = TrainConfig(min_iterations=60, max_iterations=60, window=20, batch_interior=32,
                         batch_boundary=32, width=16, layers=2, weight_bellman=1.0,
                         bellman_pool=256, batch_bellman=32, bellman_refresh=30,
                         checkpoint_every=40, convergence="paper")
    runs = [train_field(domain, GOAL, data, config, progress=False, checkpoint_dir=tmp_path,
                        resume=resume) for resume in (False, True)]
    assert runs[0][1].final_terms["bellman"] > 0
    assert runs[1][1].resumed_from == 40
    for a, b in zip(runs[0][0].model.state_dict().values(),
                    runs[1][0].model.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    plain, _ = train_field(domain, GOAL, data, config.replace(weight_bellman=0.0),
                           progress=False)
    assert not torch.equal(plain.model.f.head.weight, runs[0][0].model.f.head.weight)


def test_bad_bellman_config():
    with pytest.raises(InputError, match="weight_bellman"):
        TrainConfig(weight_bellman=-1.0)
    with pytest.raises(InputError, match="bellman_step"):
        TrainConfig(bellman_step=0.0)
    with pytest.raises(InputError, match="all_pairs"):
        TrainConfig(weight_bellman=1.0, all_pairs=True)
