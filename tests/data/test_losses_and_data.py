import numpy as np
import pytest
import torch

import cspace_geodesic as cg
from cspace_geodesic.field.losses import data_loss, eikonal_loss, soner_loss


def test_eikonal_loss_zero_for_unit_gradients():
    g = torch.nn.functional.normalize(torch.randn(50, 3), dim=1)
    assert eikonal_loss(g) == pytest.approx(0.0, abs=1e-12)
    assert eikonal_loss(2 * g) == pytest.approx(1.0)


def test_soner_loss_penalises_only_gradients_into_the_domain():
    n = torch.tensor([[0.0, 1.0], [1.0, 0.0]])
    assert soner_loss(-n, n) == 0  # distance grows toward the boundary: allowed
    assert soner_loss(n, n) == pytest.approx(1.0)
    assert soner_loss(torch.tensor([[0.0, 1.0], [0.0, 0.0]]), n) == pytest.approx(0.5)


def test_data_loss():
    d, g = torch.tensor([1.0, 2.0]), torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    assert data_loss(d, g, d, g) == 0
    assert data_loss(d + 1, g, d, g) == pytest.approx(1.0)
    assert data_loss(d, -g, d, g) == pytest.approx(4.0)


def test_dataset_is_labelled_exactly(domains, rng):
    d = domains["non_convex"]
    ref = cg.ExactPolygonReference(d, np.array([-0.5, 0.5]))
    data = cg.sample_dataset(d, ref, 25, rng)
    assert len(data) == 25 and d.contains(data.points).all()
    dist, grad = ref(data.points)
    np.testing.assert_array_equal(data.distance, dist)
    assert len(cg.sample_dataset(d, ref, 0, rng)) == 0
    with pytest.raises(cg.InputError, match="data size"):
        cg.sample_dataset(d, ref, -1, rng)


def test_noise_models(domains):
    d = domains["non_convex"]
    ref = cg.ExactPolygonReference(d, np.array([-0.5, 0.5]))
    data = cg.sample_dataset(d, ref, 20_000, np.random.default_rng(0))
    assert cg.add_noise(data, 0.0, np.random.default_rng(1)) is data
    noisy = cg.add_noise(data, 0.25, np.random.default_rng(1))
    ratio = noisy.distance / data.distance - 1
    assert np.all(ratio >= 0)  # overestimates only
    assert ratio.mean() == pytest.approx(0.25, rel=0.05)  # Exp(rate 1/η) has mean η
    np.testing.assert_allclose(np.linalg.norm(noisy.gradient, axis=1), 1.0)
    angle = np.arccos(np.clip((noisy.gradient * data.gradient).sum(1), -1, 1))
    assert 0.1 < angle.mean() < 0.4
    # the same draws scale with η: the 0.10 corruption is 0.4 x the 0.25 one
    mild = cg.add_noise(data, 0.10, np.random.default_rng(1))
    np.testing.assert_allclose(mild.distance / data.distance - 1, 0.4 * ratio, atol=1e-12)
    with pytest.raises(cg.InputError, match="noise level"):
        cg.add_noise(data, -0.1, np.random.default_rng(1))


def test_datasets_concatenate_in_order_with_their_goals():
    from cspace_geodesic.data.dataset import Dataset

    rng = np.random.default_rng(0)

    def part(n, goals):
        g = rng.normal(size=(n, 2))
        return Dataset(rng.normal(size=(n, 2)), rng.uniform(size=n),
                       g / np.linalg.norm(g, axis=1, keepdims=True),
                       rng.normal(size=(n, 2)) if goals else None)

    a, b = part(3, False), part(2, False)
    both = Dataset.concatenate([a, b], 2)
    np.testing.assert_array_equal(both.points, np.concatenate([a.points, b.points]))
    assert both.goals is None and len(Dataset.concatenate([], 2)) == 0
    c, d = part(2, True), part(1, True)
    np.testing.assert_array_equal(Dataset.concatenate([c, d], 2).goals,
                                  np.concatenate([c.goals, d.goals]))
    with pytest.raises(ValueError, match="with and without"):
        Dataset.concatenate([a, c], 2)
