"""The field's queries in chunks: ``batch`` rows at a time, the same answer as one batch."""

from __future__ import annotations

import numpy as np
import torch

from cspace_geodesic import load_domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.methods import field_method


def test_field_queries_chunked_equal_whole() -> None:
    torch.manual_seed(0)
    domain = load_domain("non_convex")
    model = field_method("soner").model_class(domain.bounds, 16, 2)
    field = Field(model=model, domain=domain, goal=np.array([-0.5, 0.5]), config=TrainConfig())
    x = np.random.default_rng(0).uniform(-1, 1, size=(1000, 2))
    d, g = field(x, batch=len(x), float64=True)
    dc, gc = field(x, batch=7, float64=True)
    np.testing.assert_allclose(dc, d, rtol=0, atol=1e-12)  # float64: rounding only
    np.testing.assert_allclose(gc, g, rtol=0, atol=1e-12)
    np.testing.assert_allclose(field(x, batch=7)[0], d, rtol=1e-5, atol=1e-5)


def test_evaluator_answers_as_the_field_call() -> None:
    """``Field.evaluator`` (the descent's per-step calls) gives the numbers of ``field(x)``
    for every closed-form method, in float64 and float32."""
    domain = load_domain("non_convex")
    x = np.random.default_rng(1).uniform(-1, 1, size=(5, 2))
    for method in ("soner", "additive", "speed"):
        torch.manual_seed(0)
        model = field_method(method).model_class(domain.bounds, 16, 2)
        field = Field(model=model, domain=domain, goal=np.array([-0.5, 0.5]),
                      config=TrainConfig(method=method))
        for float64 in (True, False):
            d, g = field.evaluator(float64=float64)(x)
            d0, g0 = field(x, float64=float64)
            assert d.dtype == g.dtype == np.float64
            np.testing.assert_array_equal(d, d0)
            np.testing.assert_array_equal(g, g0)


def test_evaluator_asks_a_subclass_through_its_own_call() -> None:
    """A Field subclass with its own ``__call__`` (the benchmarks' autograd field) is not
    bypassed by the closed form's evaluator."""

    class Halved(Field):
        def __call__(self, x, goal=None, batch=16_384, float64=False):
            d, g = super().__call__(x, goal, batch, float64)
            return 0.5 * d, g

    domain = load_domain("non_convex")
    torch.manual_seed(0)
    field = Halved(model=field_method("soner").model_class(domain.bounds, 16, 2), domain=domain,
                   goal=np.array([-0.5, 0.5]), config=TrainConfig())
    x = np.random.default_rng(2).uniform(-1, 1, size=(3, 2))
    np.testing.assert_array_equal(field.evaluator(float64=True)(x)[0], field(x, float64=True)[0])
