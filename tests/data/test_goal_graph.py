"""Dense near-goal labels from a checked graph: upper bounds of the geodesic, made
near-geodesic by the shortcuts, distance-only tuples the data loss trains on."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.goal_graph import GoalGraphConfig, goal_graph, sample_goal_ball
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.losses import data_loss
from cspace_geodesic.reference.exact_polygon import ExactPolygonReference

GOAL = np.array([-0.5, 0.5])


@pytest.fixture(scope="module")
def graph_and_truth():
    domain = load_domain("non_simply_connected")
    graph = goal_graph(domain, GOAL, GoalGraphConfig(nodes=1500, radius=1.5, neighbours=8))
    exact = ExactPolygonReference(domain, GOAL)(graph.nodes)[0]
    return domain, graph, exact


def test_labels_are_upper_bounds_made_near_geodesic(graph_and_truth):
    """Every label is a length of a free path (>= the exact geodesic); the raw graph distance
    zig-zags through the nodes, the shortcut labels are within 1 % of the geodesic at the
    median and never above the graph distance. Labels taken through a blocked segment would
    fall below the geodesic behind the hole."""
    _, graph, exact = graph_and_truth
    reach = np.isfinite(graph.label)
    assert reach.mean() > 0.99
    far = reach & (exact > 0.1)
    assert np.all(graph.label[reach] >= exact[reach] - 1e-9)
    assert np.all(graph.label[reach] <= graph.graph_distance[reach] + 1e-12)
    raw = np.median(graph.graph_distance[far] / exact[far])
    short = np.median(graph.label[far] / exact[far])
    assert raw > 1.02 and short < 1.01
    blocked = far & ~graph.visible
    assert blocked.sum() > 50
    euclid = np.linalg.norm(graph.nodes - GOAL, axis=1)
    assert np.median(graph.label[blocked] / euclid[blocked]) > 1.05  # the detour is kept
    np.testing.assert_allclose(graph.label[graph.visible], euclid[graph.visible], atol=1e-12)


def test_raw_graph_distances_without_shortcuts(graph_and_truth):
    domain, _, _ = graph_and_truth
    raw = goal_graph(domain, GOAL, GoalGraphConfig(nodes=300, radius=1.5, neighbours=8,
                                                   shortcut=False))
    np.testing.assert_array_equal(raw.label, raw.graph_distance)


def test_dataset_is_distance_only_and_the_loss_skips_its_gradient(graph_and_truth):
    _, graph, _ = graph_and_truth
    data = graph.dataset()
    assert len(data) == int(np.isfinite(graph.label[1:]).sum())
    assert np.isnan(data.gradient).all() and np.all(data.distance > 0)
    d = torch.tensor([1.0, 2.0])
    g = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    labels = torch.tensor([[0.0, 1.0], [float("nan"), float("nan")]])
    loss = data_loss(d, g, torch.tensor([1.5, 2.5]), labels)
    assert float(loss) == pytest.approx((0.25 + 2.0 + 0.25) / 2)  # the 2nd: distance only


def test_ball_sampling_and_bad_configs():
    domain = load_domain("non_convex")
    rng = np.random.default_rng(0)
    x = sample_goal_ball(domain, GOAL, 0.3, 200, rng)
    assert x.shape == (200, 2) and domain.contains(x).all()
    assert np.linalg.norm(x - GOAL, axis=1).max() <= 0.3
    near = sample_goal_ball(domain, GOAL, 0.3, 400, np.random.default_rng(1), spread="radius")
    far = sample_goal_ball(domain, GOAL, 0.3, 400, np.random.default_rng(1))
    r_near, r_far = (np.linalg.norm(p - GOAL, axis=1) for p in (near, far))
    assert np.median(r_near) < 0.8 * np.median(r_far)  # radius-uniform: about 0.15 vs 0.21
    with pytest.raises(InputError, match="spread"):
        GoalGraphConfig(spread="shell")
    with pytest.raises(InputError, match="radius"):
        GoalGraphConfig(radius=0.0)
    with pytest.raises(InputError, match="nodes and neighbours"):
        GoalGraphConfig(nodes=0)
    with pytest.raises(InputError, match="space_nodes"):
        GoalGraphConfig(space_nodes=-1)
    with pytest.raises(InputError, match="free configurations within 0.1 rad"):
        sample_goal_ball(domain, np.array([5.0, 5.0]), 0.1, 10, rng)


def test_space_nodes_label_the_whole_domain_beyond_the_ball():
    """With ``space_nodes`` the graph also holds free nodes uniform in the whole domain, in
    the same graph: labelled far outside the ball, still upper bounds of the geodesic within
    the graph's zig-zag (ratio to the exact distance >= 1, median under 1.1)."""
    domain = load_domain("non_simply_connected")
    config = GoalGraphConfig(nodes=300, radius=0.3, neighbours=8, space_nodes=1200)
    graph = goal_graph(domain, GOAL, config)
    assert len(graph.nodes) == 1501 and domain.contains(graph.nodes).all()
    far = np.linalg.norm(graph.nodes - GOAL, axis=1) > 0.3
    assert far.sum() > 1000 and np.isfinite(graph.label[far]).mean() > 0.95
    exact = ExactPolygonReference(domain, GOAL)(graph.nodes[far])[0]
    ratio = graph.label[far] / exact
    ratio = ratio[np.isfinite(ratio)]
    assert ratio.min() >= 1 - 1e-6 and np.median(ratio) < 1.1
    np.testing.assert_array_equal(goal_graph(domain, GOAL, replace(config, space_nodes=0)).nodes,
                                  graph.nodes[:301])


def test_a_field_trained_on_the_labels_follows_the_detour():
    """The lever's mechanism, on the maze (experiments/paper/domains/): the same short training
    with the graph's distance-only labels added puts the field nearer the geodesic at nodes
    whose straight way to the goal is blocked than without them (measured: median error 0.59
    against 0.98). Fails if the labels are dropped (ratio 1), if their NaN gradients poison
    the loss (non-finite), or if their distance term is masked along with the gradient's."""
    from pathlib import Path

    from cspace_geodesic.data.dataset import Dataset, sample_dataset
    from cspace_geodesic.data.sources import FixedData
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.training.trainer import train_field

    goal = np.array([-0.75, -0.75])
    maze = (Path(__file__).resolve().parents[2] / "experiments" / "paper" / "domains"
            / "maze.geojson")
    domain = load_domain(maze)
    graph = goal_graph(domain, goal, GoalGraphConfig(nodes=800, radius=4.0, neighbours=8))
    reference = ExactPolygonReference(domain, goal)
    exact = reference(graph.nodes)[0]
    few = sample_dataset(domain, reference, 10, np.random.default_rng(3))
    config = TrainConfig(min_iterations=300, max_iterations=300, width=32, layers=3,
                         batch_interior=64, batch_boundary=64, batch_data=128,
                         convergence="paper")
    blocked = np.isfinite(graph.label) & ~graph.visible & (exact > 0.3)
    assert blocked.sum() > 300
    errors = []
    for data in (few, Dataset.concatenate([few, graph.dataset()], 2)):
        field, result = train_field(domain, goal, FixedData(data), config, progress=False)
        assert np.isfinite(result.final_loss)
        errors.append(np.median(np.abs(field.distance(graph.nodes[blocked]) - exact[blocked])))
    assert errors[1] < 0.75 * errors[0]


def test_descents_blocked_by_a_wall_before_the_goal_succeed_only_with_the_labels():
    """A square with a wall between the goal and the upper half: descents of the learned
    field from graph nodes above the wall (their straight way in is blocked) reach the goal
    only when the graph's labels are in the data (measured, 80 starts, 1000 iterations, data
    weight 10: 0 without, 13 with; the rest still cut the wall's corners). Fails if the labels
    are dropped or carry no detour."""
    from shapely.geometry import Polygon, box

    from cspace_geodesic.data.dataset import Dataset, sample_dataset
    from cspace_geodesic.data.sources import FixedData
    from cspace_geodesic.domains.polygon import PolygonDomain
    from cspace_geodesic.field.config import TrainConfig
    from cspace_geodesic.planning.batch import plan_batch
    from cspace_geodesic.training.trainer import train_field

    shape = box(-1, -1, 1, 1).difference(box(-0.6, -0.4, 0.6, -0.3))
    domain = PolygonDomain(Polygon(shape.exterior.coords, [h.coords for h in shape.interiors]),
                           "wall")
    goal = np.array([0.0, -0.6])
    graph = goal_graph(domain, goal, GoalGraphConfig(nodes=800, radius=3.0, neighbours=8),
                       progress=False)
    reference = ExactPolygonReference(domain, goal)
    few = sample_dataset(domain, reference, 10, np.random.default_rng(3))
    starts = graph.nodes[np.isfinite(graph.label) & ~graph.visible & (graph.nodes[:, 1] > 0.2)]
    starts = starts[:80]
    assert len(starts) == 80
    config = TrainConfig(min_iterations=1000, max_iterations=1000, width=64, layers=3,
                         batch_interior=64, batch_boundary=64, batch_data=128,
                         weight_data=10.0, convergence="paper")
    reached = []
    for data in (few, Dataset.concatenate([few, graph.dataset()], 2)):
        field, _ = train_field(domain, goal, FixedData(data), config, progress=False)
        reached.append(sum(p.success for p in plan_batch(field, starts)))
    assert reached[0] <= 3 and reached[1] >= 8, reached


def test_lazy_edges_give_the_fully_checked_distances(graph_and_truth):
    """``lazy_shortest_paths`` checks only the edges its trees use, yet its distances are the
    Dijkstra distances over every free edge checked (a wrong laziness, e.g. stopping after the
    first tree, would route through blocked edges: shorter distances behind the hole)."""
    from cspace_geodesic.data.goal_graph import lazy_shortest_paths

    domain, graph, _ = graph_and_truth
    sparse = np.concatenate([GOAL[None], domain.sample_interior(200, np.random.default_rng(3))])
    for nodes, k in ((sparse, 12), (graph.nodes, 8)):  # long edges; the fixture's short ones
        _check_lazy_against_full(domain, nodes, k)
    lazy, _, _ = lazy_shortest_paths(domain, graph.nodes, _pairs(graph.nodes, 8))
    np.testing.assert_allclose(graph.graph_distance, lazy, rtol=1e-12)


def _pairs(nodes, k):
    from scipy.spatial import cKDTree

    _, idx = cKDTree(nodes).query(nodes, k=k + 1)
    a, b = np.repeat(np.arange(len(nodes)), k), idx[:, 1:].reshape(-1)
    return np.unique(np.sort(np.stack([a, b], axis=1), axis=1), axis=0)


def _check_lazy_against_full(domain, nodes, k):
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from cspace_geodesic.data.goal_graph import lazy_shortest_paths
    from cspace_geodesic.domains.certification import checked_segments

    pairs = _pairs(nodes, k)
    free = checked_segments(domain, nodes[pairs[:, 0]], nodes[pairs[:, 1]])
    assert (~free).sum() >= 3  # the holes block edges (35 of 1406 in the sparse graph)
    p = pairs[free]
    full = dijkstra(csr_matrix((np.linalg.norm(nodes[p[:, 0]] - nodes[p[:, 1]], axis=1),
                                (p[:, 0], p[:, 1])), shape=(len(nodes),) * 2),
                    directed=False, indices=0)
    lazy, pred, checked = lazy_shortest_paths(domain, nodes, pairs)
    np.testing.assert_allclose(lazy, full, rtol=1e-12)
    assert checked < 0.6 * len(pairs)
    reach = np.flatnonzero(pred >= 0)
    assert checked_segments(domain, nodes[pred[reach]], nodes[reach]).all()  # a free tree
