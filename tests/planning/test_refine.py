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
from cspace_geodesic.samples.descent_bank import DescentBankConfig, descent_bank, path_tail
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


def test_descent_bank_samples_along_the_failed_descents(weak_run):
    config = RefineConfig(rounds=1, starts=20, iterations=20, seed=1,
                          descent_bank=DescentBankConfig(rays_per_path=10))
    _, _, (r,) = refine_field(weak_run.field, weak_run.training_domain, weak_run.data.dataset,
                              TrainConfig(seed=0), config, progress=False)
    assert r["failed"] > 0 and r["descent_bank"]["boundary"] > 0
    assert r["descent_bank"]["free"] >= r["failed"]


def test_descent_bank_rows_are_free_obstacle_points_near_the_tails(weak_run):
    domain = weak_run.field.domain
    failed = [p.path for p in NeuralPlanner(weak_run.field).plan_batch(
        domain.sample_interior(20, np.random.default_rng(3))) if not p.success]
    assert failed
    config = DescentBankConfig(tail=0.5, spread=0.02, rays_per_path=8)
    bank = descent_bank(domain, failed, config, np.random.default_rng(0))
    assert domain.contains(bank.free).all() and domain.contains(bank.boundary).all()
    assert not bank.on_limits.any()
    np.testing.assert_allclose(np.linalg.norm(bank.normals, axis=1), 1.0, atol=1e-9)
    tails = np.concatenate([path_tail(p, 0.5) for p in failed])
    gap = np.linalg.norm(bank.free[:, None] - tails[None], axis=2).min(axis=1)
    assert gap.max() < 0.2  # seeds and their 0.02 rad perturbations


def test_path_tail_keeps_the_final_arc_length():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.5, 0.0], [1.75, 0.0]])
    np.testing.assert_array_equal(path_tail(path, 0.8), path[1:])
    np.testing.assert_array_equal(path_tail(path, 0.1), path[3:])


def test_descent_bank_needs_a_banked_domain(weak_run):
    config = RefineConfig(rounds=1, starts=5, iterations=5, descent_bank=DescentBankConfig())
    with pytest.raises(InputError, match="banked training domain"):
        refine_field(weak_run.field, weak_run.field.domain, weak_run.data.dataset,
                     TrainConfig(seed=0), config, progress=False)
    with pytest.raises(InputError, match="share"):
        DescentBankConfig(share=1.0)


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


def test_the_end_of_a_training_is_read_from_its_result():
    """Two plateau escapes of factor 4 weigh the data ×16; the learning rate in effect at the
    end replaces the configured one; a result without escapes or rate changes nothing."""
    from cspace_geodesic.planning.refine import TrainingEnd

    train = TrainConfig(weight_data=2.0, learning_rate=1e-3, escape_factor=4.0)
    end = TrainingEnd.of(2, 1.25e-4, train)
    assert end == TrainingEnd(16.0, 1.25e-4)
    tuned = end.config(train)
    assert tuned.weight_data == 32.0 and tuned.learning_rate == 1.25e-4
    assert TrainingEnd.of(0, None, train).config(train) == train


def test_refinement_restarts_by_default_and_continues_when_asked(weak_run, monkeypatch):
    """``refined_run`` fine-tunes from the configuration as given (continuing where training
    ended was measured worse: experiments/mbm/refine_repair.py); with ``end`` each round's
    fine-tuning continues that end and the next round continues the one before."""
    from dataclasses import replace

    import cspace_geodesic.planning.refine as refine

    seen = []
    real = refine.train_field

    def spy(domain, goal, data, config, **kw):
        seen.append((config.weight_data, config.learning_rate))
        return real(domain, goal, data, config, **kw)

    monkeypatch.setattr(refine, "train_field", spy)
    train = TrainConfig(seed=0, min_iterations=40, max_iterations=40, learning_rate=1e-3)
    config = RefineConfig(rounds=2, starts=20, iterations=10, seed=1)
    ended = replace(weak_run, result=replace(weak_run.result, escapes=(10, 20),
                                             learning_rate=2.5e-4))
    run = refine.refined_run(ended, train, config, progress=False)
    assert seen == [(train.weight_data, 1e-3)] * len(run.refine) and len(seen) == 2
    seen.clear()
    _, _, rounds = refine.refine_field(
        weak_run.field, weak_run.training_domain, weak_run.data.dataset, train, config,
        progress=False, end=refine.TrainingEnd.of(len(ended.result.escapes),
                                                  ended.result.learning_rate, train))
    assert len(seen) == len(rounds) == 2
    assert seen[0] == (16.0 * train.weight_data, 2.5e-4)
    assert seen[1][0] >= seen[0][0] and seen[1][1] <= seen[0][1]
    assert rounds[0]["weight_data"] == seen[1][0]
