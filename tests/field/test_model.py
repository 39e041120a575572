import numpy as np
import pytest
import torch

from cspace_geodesic.field.model import GeodesicModel, ResMLP

BOUNDS = np.array([[-1.0, -2.0], [3.0, 1.0]])


def model64(seed=0, dim=2):
    torch.manual_seed(seed)
    bounds = BOUNDS if dim == 2 else np.stack([-np.ones(dim), np.ones(dim)])
    return GeodesicModel(bounds).double()


def test_architecture_is_the_papers():
    m = GeodesicModel(BOUNDS)
    assert isinstance(m.f, ResMLP)
    linears = [mod for mod in m.f.modules() if isinstance(mod, torch.nn.Linear)]
    assert [lin.out_features for lin in linears] == [128] * 5 + [1]
    assert linears[0].in_features == 4  # [x, y] concatenated


def test_symmetric_zero_on_diagonal_and_above_euclidean():
    m = model64()
    g = torch.Generator().manual_seed(0)
    x, y = torch.rand(200, 2, generator=g, dtype=torch.float64), torch.rand(
        200, 2, generator=g, dtype=torch.float64)
    torch.testing.assert_close(m(x, y), m(y, x), rtol=0, atol=1e-14)
    assert torch.all(m(x, x) == 0)
    assert torch.all(m(x, y) >= torch.linalg.vector_norm(x - y, dim=1))


@pytest.mark.parametrize("dim", [2, 7])
def test_gradient_matches_finite_differences(dim):
    m = model64(dim=dim)
    g = torch.Generator().manual_seed(1)
    x = torch.rand(20, dim, generator=g, dtype=torch.float64) * 1.6 - 0.8
    y = torch.rand(20, dim, generator=g, dtype=torch.float64) * 1.6 - 0.8
    _, grad = m.distance_and_gradient(x, y)
    h = 1e-6
    fd = torch.stack([(m(x + h * e, y) - m(x - h * e, y)) / (2 * h)
                      for e in torch.eye(dim, dtype=torch.float64)], dim=1)
    torch.testing.assert_close(grad, fd, rtol=1e-6, atol=1e-7)


def test_inputs_normalised_by_bounds():
    m = GeodesicModel(BOUNDS)
    torch.testing.assert_close(m.center, torch.tensor([1.0, -0.5]))
    torch.testing.assert_close(m.half_extent, torch.tensor([2.0, 1.5]))
    with pytest.raises(ValueError, match="bounds"):
        GeodesicModel(np.array([[0.0, 0.0], [1.0, 0.0]]))
