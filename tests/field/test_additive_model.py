"""The additive factorisation d = r + (1 − exp(−r/ℓ))τ (field/additive_model.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cspace_geodesic import Field, TrainConfig, load_domain
from cspace_geodesic.field.additive_model import ADDITIVE_LENGTH, AdditiveModel
from cspace_geodesic.field.closed_form import distance_and_gradient
from cspace_geodesic.training.trainer import seeded_model

BOUNDS = np.array([[-1.0, -2.0, -3.0], [1.0, 2.0, 3.0]])


@pytest.fixture
def model() -> AdditiveModel:
    m = seeded_model(BOUNDS, TrainConfig(method="additive", seed=3))
    assert type(m) is AdditiveModel
    return m.double()


def test_closed_form_is_autograd_and_the_distance_is_at_least_euclidean(model) -> None:
    rng = np.random.default_rng(0)
    y = torch.tensor(rng.uniform(-1, 1, size=(1, 3))).expand(40, 3)
    x = y + torch.tensor(rng.normal(size=(40, 3))) * torch.logspace(-4, 0, 40)[:, None]
    with torch.no_grad():
        d, g = distance_and_gradient(model, x, y, "closed_form")
    d_ref, g_ref = model.distance_and_gradient(x, y)
    torch.testing.assert_close(d, d_ref.detach(), rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(g, g_ref.detach(), rtol=1e-8, atol=1e-10)
    r = torch.linalg.vector_norm(x - y, dim=1)
    assert (d >= r - 1e-12).all()
    torch.testing.assert_close(model(y, x), d)  # symmetric
    assert float(model(y[:1], y[:1]).detach()) == 0.0


def test_far_from_the_goal_the_offset_is_additive(model) -> None:
    """Beyond a few ℓ, d − r is τ itself: a bounded offset, not a factor of r."""
    x = torch.tensor([[0.9, 1.5, 2.0]], dtype=torch.float64)
    y = torch.tensor([[-0.5, -1.0, -2.0]], dtype=torch.float64)
    r = torch.linalg.vector_norm(x - y, dim=1)
    assert float(r) > 30 * ADDITIVE_LENGTH
    torch.testing.assert_close(model(x, y) - r, model.symmetric_f(x, y), rtol=1e-9, atol=1e-12)


def test_a_field_of_the_method_saves_and_loads(tmp_path) -> None:
    domain = load_domain("convex")
    config = TrainConfig(method="additive", seed=1)
    m = seeded_model(domain.bounds, config)
    field = Field(m, domain, np.array([0.5, 0.5]), config)
    field.save(tmp_path / "f")
    back = Field.load(tmp_path / "f")
    assert type(back.model) is AdditiveModel
    q = np.array([[0.2, 0.3], [0.7, 0.6]])
    np.testing.assert_allclose(back(q)[0], field(q)[0])
