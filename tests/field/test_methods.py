"""The registry of field methods: the one place that says which methods and training steps
exist; an unknown method, or a step a method lacks, is an error naming the choices."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cspace_geodesic import Field, InputError, TrainConfig, load_domain
from cspace_geodesic.field.closed_form import batch_distance_and_gradient, distance_and_gradient
from cspace_geodesic.field.methods import METHODS, TRAINING_STEPS, FieldMethod, field_method
from cspace_geodesic.field.model import GeodesicModel

BOUNDS = np.array([[-1.0, -1.0], [1.0, 1.0]])


class PlainModel(GeodesicModel):
    """A model whose method has no closed form: it trains with autograd only."""


@pytest.fixture
def plain(monkeypatch) -> FieldMethod:
    """A method registered for this test only, without a closed-form step."""
    method = FieldMethod("plain", "the Soner losses, autograd only", PlainModel, None,
                         uses_speed=False, physics_terms=METHODS["soner"].physics_terms)
    monkeypatch.setitem(METHODS, "plain", method)
    return method


def test_registry_lists_the_methods_and_their_steps() -> None:
    assert sorted(METHODS) == ["additive", "soner", "speed"]
    for name, method in METHODS.items():
        assert method.name == name and field_method(name) is method
        assert method.training_steps == TRAINING_STEPS  # all have a closed form
    assert METHODS["speed"].uses_speed and not METHODS["soner"].uses_speed


def test_unknown_method_names_the_choices() -> None:
    with pytest.raises(InputError, match=r"'method' must be one of \['additive', 'soner', "
                                         r"'speed'\], got 'ntfield'"):
        TrainConfig(method="ntfield")
    with pytest.raises(InputError, match=r"unknown field method 'ntfield'; expected one of "
                                         r"\['additive', 'soner', 'speed'\]"):
        field_method("ntfield")


def test_unknown_step_names_the_choices() -> None:
    with pytest.raises(InputError, match=r"'training_step' must be one of \['closed_form', "
                                         r"'compiled', 'autograd'\] for method 'speed', got "
                                         r"'fast'"):
        TrainConfig(method="speed", training_step="fast")


def test_a_registered_method_without_closed_form_refuses_it(plain) -> None:
    assert plain.training_steps == ("autograd",)
    with pytest.raises(InputError, match=r"\['additive', 'plain', 'soner', 'speed'\]"):
        TrainConfig(method="ntfield")  # the choices come from the registry
    for step in ("closed_form", "compiled"):
        with pytest.raises(InputError, match=rf"'training_step' must be one of \['autograd'\] "
                                             rf"for method 'plain', got '{step}'"):
            TrainConfig(method="plain", training_step=step)
    TrainConfig(method="plain", training_step="autograd")  # accepted
    torch.manual_seed(0)
    model = PlainModel(BOUNDS)
    x = torch.rand(4, 2) * 2 - 1
    y = torch.zeros(4, 2)
    for step in ("closed_form", "compiled"):  # an error, not a silent autograd fallback
        with pytest.raises(InputError, match=rf"training step '{step}': field method 'plain' "
                                             rf"implements \['autograd'\]"):
            distance_and_gradient(model, x, y, step)
        with pytest.raises(InputError, match="implements"):
            batch_distance_and_gradient(model, y[0], {"interior": x}, step)
    d, g = distance_and_gradient(model, x, y, "autograd")
    d0, g0 = model.distance_and_gradient(x, y)
    torch.testing.assert_close(d, d0)
    torch.testing.assert_close(g, g0)


def test_a_model_of_no_registered_method_is_refused() -> None:
    class Stray(GeodesicModel):
        pass

    x = torch.zeros(1, 2)
    with pytest.raises(InputError, match=r"Stray is no registered field method; expected one "
                                         r"of \['GeodesicModel', 'AdditiveModel', 'SpeedModel'\]"):
        distance_and_gradient(Stray(BOUNDS), x, x, "autograd")


def test_field_of_a_method_without_closed_form_answers_by_autograd(plain) -> None:
    domain = load_domain("convex")
    config = TrainConfig(method="plain", training_step="autograd")
    torch.manual_seed(0)
    model = PlainModel(domain.bounds, 16, 2)
    field = Field(model, domain, np.array([-0.5, 0.5]), config)
    x = domain.sample_interior(5, np.random.default_rng(0))
    d, g = field(x)
    d0, g0 = model.distance_and_gradient(torch.tensor(x, dtype=torch.float32),
                                         torch.tensor([[-0.5, 0.5]]).expand(5, 2))
    np.testing.assert_allclose(d, d0.detach().numpy(), rtol=1e-6)
    np.testing.assert_allclose(g, g0.detach().numpy(), rtol=1e-6)
