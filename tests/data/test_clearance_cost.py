"""The clearance-aware travel cost (issue 43, item 1): its speed, the cost labels along a data
path, the goal graph weighed by it, the Soner method's Eikonal term ‖∇T‖ = 1/S, and a robot run
that learns it."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from robot_fixtures import CACHE_DIR, SMALL_RUN, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.clearance_cost import (
    ClearanceCost,
    ClearanceCostConfig,
    cost_label_path,
)
from cspace_geodesic.data.goal_graph import GoalGraphConfig, goal_graph
from cspace_geodesic.data.goal_paths import label_path
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.config import TrainConfig, run_defining
from cspace_geodesic.field.losses import TrainingBatch
from cspace_geodesic.field.methods import field_method
from cspace_geodesic.training.robot import train_robot

GOAL = np.array([-0.5, 0.5])


def test_the_speed_is_clearance_over_c_max_clipped():
    cost = ClearanceCost(c_max=0.2, s_min=0.25)
    np.testing.assert_allclose(cost.speed(np.array([0.0, 0.01, 0.1, 0.2, 0.5, np.inf])),
                               [0.25, 0.25, 0.5, 1.0, 1.0, 1.0])
    for bad in ({"c_max": 0.0, "s_min": 0.2}, {"c_max": 0.1, "s_min": 0.0},
                {"c_max": 0.1, "s_min": 1.0}, {"c_max": np.nan, "s_min": 0.2}):
        with pytest.raises(InputError, match="clearance cost"):
            ClearanceCost(**bad)


def test_path_labels_integrate_the_slowness_along_the_path():
    """The cost to go of each point is the trapezoid integral of 1/S over the rest of the path
    (integrated here independently, on a fine subdivision), its gradient 1/S times the
    geometric label's; where every point is in the open (S = 1) the labels are the lengths."""
    domain = load_domain("non_simply_connected")
    path = np.array([[0.8, -0.8], [0.6, 0.2], [0.0, 0.6], GOAL])
    geometric = label_path(path, 0.05)
    c = domain.obstacle_distance(np.concatenate([geometric.points, path[-1:]]))
    cost = ClearanceCost(c_max=float(np.quantile(c, 0.8)), s_min=0.2)
    got = cost_label_path(domain, path, 0.05, cost)
    np.testing.assert_array_equal(got.points, geometric.points)
    rate = 1.0 / cost.speed(c)
    s = np.append(geometric.distance, 0.0)
    for i in (0, len(geometric) // 2, len(geometric) - 1):
        expected = np.trapezoid(rate[i:], -s[i:])
        assert got.distance[i] == pytest.approx(expected, rel=1e-12)
    assert np.all(got.distance >= geometric.distance - 1e-12)
    assert np.all(got.distance <= geometric.distance / cost.s_min + 1e-12)
    np.testing.assert_allclose(np.linalg.norm(got.gradient, axis=1), rate[:-1], rtol=1e-12)
    open_air = cost_label_path(domain, path, 0.05, ClearanceCost(1e-9, 0.2))
    np.testing.assert_allclose(open_air.distance, geometric.distance, rtol=1e-12)
    np.testing.assert_allclose(open_air.gradient, geometric.gradient, rtol=1e-12)


def test_the_goal_graph_weighs_its_edges_by_the_cost():
    domain = load_domain("non_simply_connected")
    config = GoalGraphConfig(nodes=600, radius=1.5, neighbours=8)
    lengths = goal_graph(domain, GOAL, config)
    same = goal_graph(domain, GOAL, config, cost=ClearanceCost(1e-9, 0.2))  # S = 1 everywhere
    np.testing.assert_allclose(same.label, lengths.label, rtol=1e-12)
    cost = ClearanceCost(c_max=0.3, s_min=0.2)
    costed = goal_graph(domain, GOAL, config, cost=cost)
    reach = np.isfinite(lengths.label)
    assert np.all(costed.label[reach] >= lengths.label[reach] - 1e-12)
    assert np.all(costed.label[reach] <= lengths.label[reach] / cost.s_min + 1e-9)
    assert np.mean(costed.label[reach] > lengths.label[reach] * 1.01) > 0.5
    # a node that sees the goal: at most the straight segment's cost (trapezoid at its ends)
    rate = 1.0 / cost.speed(domain.obstacle_distance(costed.nodes))
    direct = np.linalg.norm(costed.nodes - GOAL, axis=1) * 0.5 * (rate + rate[0])
    seen = costed.visible & reach
    assert np.all(costed.label[seen] <= direct[seen] + 1e-12)


def test_the_soner_eikonal_term_follows_the_speed():
    """With the batch's speed S the Soner method's Eikonal term is mean (S‖∇T‖ − 1)² over the
    interior points (the boundary's speeds after them are not read); without it ‖∇d‖ = 1."""
    grad = torch.tensor([[2.0, 0.0], [0.0, 1.0]])
    normals = torch.tensor([[1.0, 0.0]])
    fields = {"interior": (torch.zeros(2), grad), "boundary": (torch.zeros(1), -normals)}
    config = TrainConfig(weight_eikonal=1.0, weight_soner=1.0)
    soner = field_method("soner")
    plain = soner.physics_terms(fields, TrainingBatch({}, {}, normals), config)
    assert plain["eikonal"].item() == pytest.approx(0.5)  # ((2 - 1)² + 0) / 2
    speed = torch.tensor([0.5, 1.0, 7.0])
    fast = soner.physics_terms(fields, TrainingBatch({}, {}, normals, speed), config)
    assert fast["eikonal"].item() == pytest.approx(0.0)
    assert fast["soner"].item() == plain["soner"].item()


def test_config_checks_and_keys_without_the_cost():
    with pytest.raises(InputError, match="cost_c_max"):
        TrainConfig(cost_c_max=-0.1)
    with pytest.raises(InputError, match="cost_s_min"):
        TrainConfig(cost_c_max=0.1, cost_s_min=1.0)
    with pytest.raises(InputError, match="Soner methods"):
        TrainConfig(method="speed", training_step="autograd", cost_c_max=0.1)
    off = run_defining({"seed": 0, "cost_c_max": 0.0, "cost_s_min": 0.2})
    assert off == {"seed": 0}  # keys made before the cost existed stay valid
    on = {"seed": 0, "cost_c_max": 0.1, "cost_s_min": 0.2}
    assert run_defining(on) == on


def test_a_robot_run_learns_the_cost():
    """planar2 with the cost: c_max is the free bank's clearance quantile, the data labels are
    the costs along the same paths (>= their lengths), and the field's training config
    carries the cost."""
    domain = robot_domain("planar2")
    config = replace(SMALL_RUN, clearance_cost=ClearanceCostConfig(quantile=0.5, s_min=0.25),
                     goal_graph=GoalGraphConfig(nodes=300, radius=1.0, neighbours=8))
    train = TrainConfig(seed=0, min_iterations=30, max_iterations=30)
    run = train_robot(domain, config, train, cache_dir=CACHE_DIR, progress=False)
    plain = train_robot(domain, replace(config, clearance_cost=None), train,
                        cache_dir=CACHE_DIR, progress=False)
    free = run.bank.free[:ClearanceCostConfig().sample]
    assert run.cost.c_max == pytest.approx(float(np.quantile(
        domain.obstacle_distance(free), 0.5)), rel=1e-12)
    assert (run.field.config.cost_c_max, run.field.config.cost_s_min) == (run.cost.c_max, 0.25)
    assert plain.cost is None and plain.field.config.cost_c_max == 0.0
    np.testing.assert_array_equal(run.data.dataset.points, plain.data.dataset.points)
    assert np.all(run.data.dataset.distance >= plain.data.dataset.distance - 1e-12)
    assert np.mean(run.data.dataset.distance > plain.data.dataset.distance * 1.001) > 0.5
    np.testing.assert_array_equal(run.labels.points, plain.labels.points)  # the same nodes
    assert np.all(run.labels.distance >= plain.labels.distance - 1e-12)
    with pytest.raises(InputError, match="clearance-aware cost"):
        train_robot(domain, replace(config, goal_graph=None), train.replace(all_pairs=True),
                    cache_dir=CACHE_DIR, progress=False)
