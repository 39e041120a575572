"""Refinement from failures: paths from the failed starts become data, the field is fine-tuned
from its own weights."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from robot_fixtures import CACHE_DIR, SMALL_RUN, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.goal_paths import label_path
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.refine import (
    RefineConfig,
    learn_from_path,
    refine_field,
    repair_segment,
)
from cspace_geodesic.training.robot import train_robot
from cspace_geodesic.training.trainer import train_field


@pytest.fixture(scope="module")
def weak_run():
    """A planar2 field trained for 40 iterations: most descents fail."""
    return train_robot(robot_domain("planar2"), SMALL_RUN,
                       TrainConfig(seed=0, min_iterations=40, max_iterations=40),
                       cache_dir=CACHE_DIR, progress=False)


def test_fine_tuning_starts_from_the_given_weights(weak_run):
    one = TrainConfig(seed=5, min_iterations=1, max_iterations=1)
    tuned, _ = train_field(weak_run.training_domain, weak_run.field.goal,
                           FixedData(weak_run.data.dataset), one, progress=False,
                           initial=weak_run.field.model)
    fresh, _ = train_field(weak_run.training_domain, weak_run.field.goal,
                           FixedData(weak_run.data.dataset), one, progress=False)
    start = torch.cat([p.detach().flatten() for p in weak_run.field.model.parameters()])
    after = torch.cat([p.detach().flatten() for p in tuned.model.parameters()])
    other = torch.cat([p.detach().flatten() for p in fresh.model.parameters()])
    assert float((after - start).abs().max()) < 2e-3  # one Adam step of lr 1e-3
    assert float((other - start).abs().max()) > 0.05


def test_failed_starts_become_data_paths(weak_run):
    config = RefineConfig(rounds=1, starts=20, iterations=20, seed=1)
    field, data, rounds = refine_field(weak_run.field, weak_run.training_domain,
                                       weak_run.data.dataset, TrainConfig(seed=0), config,
                                       progress=False)
    (r,) = rounds
    assert r["starts"] == 20 and r["failed"] > 0 and r["paths"] == r["failed"]
    assert len(data) == len(weak_run.data.dataset) + r["points"] and r["points"] > 0
    new = slice(len(weak_run.data.dataset), len(data))
    assert np.all(data.distance[new] > 0)
    np.testing.assert_allclose(np.linalg.norm(data.gradient[new], axis=1), 1.0, atol=1e-9)
    assert field.domain is weak_run.field.domain
    assert not torch.equal(next(field.model.parameters()),
                           next(weak_run.field.model.parameters()))


def test_bad_refine_config():
    with pytest.raises(InputError, match="rounds"):
        RefineConfig(rounds=0)
    with pytest.raises(InputError, match="spacing"):
        RefineConfig(spacing=0)


def test_repair_segment_is_the_repaired_part(weak_run):
    planner = NeuralPlanner(weak_run.field)
    start = np.array(weak_run.field.domain.robot.config.named("straight_right"))
    raw = planner.plan(start)
    hybrid = planner.plan_hybrid(start, raw=raw)
    assert not raw.success and hybrid.success and hybrid.repaired
    segment = repair_segment(raw, hybrid)
    np.testing.assert_array_equal(segment[0], raw.path[-1])
    np.testing.assert_array_equal(segment[-1], weak_run.field.goal)
    assert len(raw.path) + len(segment) - 1 == len(hybrid.path)
    assert repair_segment(raw, raw) is None  # nothing repaired
    other = planner.plan(np.array([2.3, -0.5]))
    with pytest.raises(ValueError, match="does not continue"):
        repair_segment(other, hybrid)


def test_learn_from_path_refuses_bad_input(weak_run):
    field, domain, data = weak_run.field, weak_run.training_domain, weak_run.data.dataset
    path = np.array([[0.0, 0.0], field.goal])
    with pytest.raises(InputError, match="iterations must be an integer >= 1"):
        learn_from_path(field, domain, data, path, TrainConfig(), 0)
    with pytest.raises(InputError, match="not at the field's goal"):
        learn_from_path(field, domain, data, path[::-1], TrainConfig(), 1)
    tuned, more, n = learn_from_path(field, domain, data, path, TrainConfig(seed=0), 1,
                                     progress=False)
    assert n == len(label_path(path, 0.05)) and len(more) == len(data) + n
