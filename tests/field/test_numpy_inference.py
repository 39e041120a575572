"""field/numpy_inference.py: the numpy evaluator of a frozen field answers what torch's
autograd answers (float64), and declines the models it does not cover."""

import numpy as np
import pytest
import torch

from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.field.numpy_inference import numpy_goal_evaluator


@pytest.mark.parametrize("dim", [2, 7])
def test_matches_autograd(dim):
    torch.manual_seed(dim)
    bounds = np.stack([-np.arange(1, dim + 1) * 0.7, np.arange(1, dim + 1) * 1.1])
    model = GeodesicModel(bounds, 32, 5).double()
    for p in model.f.parameters():  # away from the initial weights, so every layer counts
        p.data.add_(0.3 * torch.randn_like(p))
    rng = np.random.default_rng(0)
    goal = rng.uniform(bounds[0], bounds[1])
    x = rng.uniform(bounds[0], bounds[1], size=(9, dim))
    x[0] = goal  # d = 0 at the goal, gradient by the subgradient convention
    d, g = numpy_goal_evaluator(model, goal)(x)
    xt = torch.tensor(x)
    dt, gt = model.distance_and_gradient(xt, torch.tensor(goal).expand_as(xt))
    np.testing.assert_allclose(d, dt.detach().numpy(), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(g[1:], gt.detach().numpy()[1:], rtol=1e-9, atol=1e-10)
    assert d[0] == 0


def test_declines_what_it_does_not_cover():
    model = GeodesicModel(np.array([[-1.0, -1.0], [1.0, 1.0]]), 16, 3, features=4)
    assert numpy_goal_evaluator(model, np.zeros(2)) is None
