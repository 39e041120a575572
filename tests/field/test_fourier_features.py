"""The Fourier-feature input (TrainConfig.fourier_features): its gradient, its checkpoint,
its bad values. (The closed form's equality with the double backward, with and without it:
tests/field/test_fast_gradient.py.)"""

import numpy as np
import pytest
import torch

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.model import FourierEncoding, GeodesicModel
from cspace_geodesic.training.trainer import seeded_model


def test_encoding_vjp_is_the_transposed_jacobian():
    """``vjp`` against autograd's Jacobian of the encoding at random points (fails if a sign
    or the sin / cos halves are swapped)."""
    torch.manual_seed(3)
    enc = FourierEncoding(3, 5, 2.0).double()
    z = torch.randn(4, 3, dtype=torch.float64)
    v = torch.randn(4, enc.out_dim, dtype=torch.float64)
    jac = torch.autograd.functional.jacobian(enc, z)  # [4, out, 4, 3]
    expected = torch.stack([v[n] @ jac[n, :, n, :] for n in range(4)])
    torch.testing.assert_close(enc.vjp(z, v), expected, rtol=1e-12, atol=1e-12)
    assert enc(z).shape == (4, 3 + 2 * 5)


def test_seeded_frequencies_and_a_checkpoint_round_trip(tmp_path):
    """The frequencies follow the seed, are saved with the weights, and a loaded field answers
    what the trained one did; a model without features has no encoding (the paper's net)."""
    domain = load_domain("non_convex")
    config = TrainConfig(seed=4, fourier_features=12, fourier_scale=3.0, width=16, layers=2)
    model = seeded_model(domain.bounds, config)
    again = seeded_model(domain.bounds, config)
    other = seeded_model(domain.bounds, config.replace(seed=5))
    torch.testing.assert_close(model.encoding.frequencies, again.encoding.frequencies)
    assert not torch.equal(model.encoding.frequencies, other.encoding.frequencies)
    assert model.encoding.frequencies.std() == pytest.approx(2 * np.pi * 3.0, rel=0.35)
    assert seeded_model(domain.bounds, TrainConfig(width=16, layers=2)).encoding is None
    goal = np.array([-0.5, 0.5])
    field = Field(model=model.eval(), domain=domain, goal=goal, config=config)
    field.save(tmp_path / "f")
    loaded = Field.load(tmp_path / "f")
    pts = domain.sample_interior(50, np.random.default_rng(0))
    for a, b in zip(field(pts), loaded(pts), strict=True):
        np.testing.assert_allclose(b, a, rtol=0, atol=0)


@pytest.mark.parametrize("field, value", [("fourier_features", -1), ("fourier_scale", 0.0)])
def test_bad_values_name_the_field(field, value):
    with pytest.raises(InputError, match=field):
        TrainConfig(**{field: value})
    with pytest.raises(ValueError, match="Fourier"):
        GeodesicModel(np.array([[0.0, 0.0], [1.0, 1.0]]), 8, 1, -1 if "features" in field else 4,
                      1.0 if "features" in field else 0.0)
