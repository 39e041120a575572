import numpy as np
import pytest
import torch

import cspace_geodesic as cg
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.samples.curriculum import GrowingRegion
from cspace_geodesic.training.adaptive_sampling import ResidualResampler

GOAL = np.array([-0.5, 0.5])


def test_graph_region_grows_through_the_free_space_not_through_walls(domains):
    d = domains["non_convex"]
    exact = cg.ExactPolygonReference(d, GOAL)
    rng = np.random.default_rng(0)
    region = GrowingRegion(d, GOAL, iterations=100, metric="graph", rng=rng)
    true_reach = exact(d.sample_interior(4000, rng))[0].max()
    assert true_reach <= region.reach <= 1.15 * true_reach
    for step in (0, 40, 80):
        r = region.radius(step)
        pts = region.sample_interior(300, step, rng)
        assert len(pts) == 300
        # graph paths are real free paths: the true geodesic distance never exceeds r
        assert exact(pts)[0].max() <= r + 1e-9
        bpts, normals = region.sample_boundary(50, step, rng)
        assert len(bpts) == len(normals)
    # the Euclidean ball, by contrast, reaches behind the wall
    ball = GrowingRegion(d, GOAL, iterations=100, metric="euclidean")
    pts = ball.sample_interior(300, 40, rng)
    assert exact(pts)[0].max() > ball.radius(40) + 0.5
    assert not region.active(100) and region.active(99)


def test_residual_resampler_favours_high_residual_points(domains):
    d = domains["non_convex"]
    torch.manual_seed(0)
    model = GeodesicModel(d.bounds)
    goal = torch.tensor(GOAL, dtype=torch.float32)
    sampler = ResidualResampler(d, goal, fraction=1.0, pool_size=2000)
    rng = np.random.default_rng(0)

    def residual(x):
        xt = torch.as_tensor(x, dtype=torch.float32)
        _, g = model.distance_and_gradient(xt, goal.expand_as(xt))
        return ((torch.linalg.vector_norm(g, dim=1) - 1) ** 2).detach().numpy()

    chosen = sampler.sample(model, 2000, 0, rng)
    assert chosen.shape == (2000, 2) and d.contains(chosen).all()
    pool = residual(sampler._pool)
    weighted = (pool ** 3).sum() / (pool ** 2).sum()  # E[res] under p ∝ res²
    assert weighted > pool.mean()
    # the draw follows the residual weighting, not the uniform one
    assert residual(chosen).mean() > pool.mean() + 0.7 * (weighted - pool.mean())


def test_new_config_fields_are_validated():
    with pytest.raises(cg.InputError, match="curriculum_metric"):
        cg.TrainConfig(curriculum_metric="manhattan")
    with pytest.raises(cg.InputError, match="adaptive_fraction"):
        cg.TrainConfig(adaptive_fraction=1.5)
    with pytest.raises(cg.InputError, match="curriculum_iterations"):
        cg.TrainConfig(curriculum_iterations=-1)


def test_farthest_placement_spreads_data_through_the_free_space(domains):
    d = domains["non_convex"]
    exact = cg.ExactPolygonReference(d, GOAL)
    rng = np.random.default_rng(0)
    far = cg.sample_dataset(d, exact, 1, rng, placement="farthest", goal=GOAL)
    top = exact(d.sample_interior(4000, rng))[0].max()
    assert far.distance[0] > 0.95 * top  # the single point goes where the goal is farthest
    ten = cg.sample_dataset(d, exact, 10, rng, placement="farthest", goal=GOAL)
    assert d.contains(ten.points).all()
    gaps = np.linalg.norm(ten.points[:, None] - ten.points[None], axis=2)
    assert gaps[np.triu_indices(10, 1)].min() > 0.2  # 10 uniform draws: typically ~0.16
    np.testing.assert_array_equal(ten.distance, exact(ten.points)[0])
    with pytest.raises(cg.InputError, match="placement"):
        cg.sample_dataset(d, exact, 3, rng, placement="grid")
