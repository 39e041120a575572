"""The closed-form training step equals autograd's double backward (losses, weight gradients)."""

import numpy as np
import pytest
import torch

import cspace_geodesic as cg
from cspace_geodesic.field.additive_model import AdditiveModel
from cspace_geodesic.field.closed_form import (
    batch_distance_and_gradient,
    distance_and_gradient,
    goal_distance_and_gradient,
    mlp_value_and_gradient,
)
from cspace_geodesic.field.losses import data_loss, eikonal_loss, soner_loss
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.field.speed_model import SpeedModel

GOAL = np.array([-0.5, 0.5])


def make(cls=GeodesicModel, dim=2, dtype=torch.float64, width=128, layers=5, seed=0,
         features=0):
    torch.manual_seed(seed)
    bounds = np.stack([-2.0 * np.ones(dim), 3.0 * np.ones(dim) + np.arange(dim)])
    return cls(bounds, width, layers, features, 1.5).to(dtype)


def batches(dim, dtype, seed=1, n=256, n_data=200):
    g = torch.Generator().manual_seed(seed)
    r = lambda *s: torch.rand(*s, generator=g, dtype=dtype) * 4 - 1.5  # noqa: E731
    unit = lambda k: torch.nn.functional.normalize(  # noqa: E731
        torch.randn(k, dim, generator=g, dtype=dtype), dim=1)
    return ({"eikonal": r(n, dim), "soner": r(n, dim), "data": r(n_data, dim)}, unit(n),
            torch.rand(n_data, generator=g, dtype=dtype) * 3, unit(n_data))


def step(model, step_name, parts, normals, d_gt, g_gt, goal):
    """The trainer's loss terms (Soner weight 100) and the weight gradients of their sum."""
    model.zero_grad(set_to_none=True)
    f = batch_distance_and_gradient(model, goal, parts, step_name)
    terms = {"eikonal": eikonal_loss(f["eikonal"][1]),
             "soner": 100.0 * soner_loss(f["soner"][1], normals),
             "data": data_loss(*f["data"], d_gt, g_gt)}
    sum(terms.values()).backward()
    return ({k: float(v.detach()) for k, v in terms.items()},
            [p.grad.clone() for p in model.parameters()])


@pytest.mark.parametrize("dim", [2, 7])
@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-10), (torch.float32, 1e-5)])
@pytest.mark.parametrize("features", [0, 16])
def test_losses_and_weight_gradients_equal_the_double_backward(dim, dtype, tol, features):
    """With and without the Fourier encoding (features > 0: the chain rule through it)."""
    model = make(dim=dim, dtype=dtype, features=features)
    parts, normals, d_gt, g_gt = batches(dim, dtype)
    goal = torch.full((dim,), 0.1, dtype=dtype)
    base_terms, base_grads = step(model, "autograd", parts, normals, d_gt, g_gt, goal)
    fast_terms, fast_grads = step(model, "closed_form", parts, normals, d_gt, g_gt, goal)
    for k in base_terms:
        assert abs(fast_terms[k] - base_terms[k]) <= tol * max(1.0, abs(base_terms[k])), k
    for a, b in zip(base_grads, fast_grads, strict=True):
        scale = max(1.0, float(a.abs().max()))
        assert float((a - b).abs().max()) <= tol * scale


@pytest.mark.parametrize("cls", [GeodesicModel, SpeedModel])
@pytest.mark.parametrize("dim, width, layers", [(2, 128, 5), (7, 128, 5), (3, 16, 1),
                                                (2, 8, 2)])
def test_distance_gradient_and_their_weight_gradients(cls, dim, width, layers):
    model = make(cls, dim, width=width, layers=layers)
    g = torch.Generator().manual_seed(2)
    x = torch.rand(40, dim, generator=g, dtype=torch.float64) * 4 - 1.5
    y = torch.rand(40, dim, generator=g, dtype=torch.float64)
    d0, g0 = model.distance_and_gradient(x, y, create_graph=True)
    ((d0 ** 2).mean() + (g0 ** 3).sum()).backward()
    ref = [p.grad.clone() for p in model.parameters()]
    model.zero_grad(set_to_none=True)
    d1, g1 = distance_and_gradient(model, x, y)
    ((d1 ** 2).mean() + (g1 ** 3).sum()).backward()
    torch.testing.assert_close(d1, d0, rtol=0, atol=1e-12)
    torch.testing.assert_close(g1, g0, rtol=0, atol=1e-12)
    for a, b in zip(ref, [p.grad for p in model.parameters()], strict=True):
        torch.testing.assert_close(b, a, rtol=1e-10, atol=1e-12)


def test_input_gradient_matches_finite_differences():
    model = make(dim=3)
    z = torch.rand(10, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        _, grad = mlp_value_and_gradient(model.f, z)
        h = 1e-6
        fd = torch.stack([(model.f(z + h * e) - model.f(z - h * e)) / (2 * h)
                          for e in torch.eye(6, dtype=torch.float64)], dim=1)
    torch.testing.assert_close(grad, fd, rtol=1e-6, atol=1e-8)


def test_inference_needs_no_graph_and_zero_distance_has_zero_gradient():
    model = make(dim=2, dtype=torch.float32)
    x = torch.tensor([[0.3, -0.2], [0.1, 0.1]])
    y = torch.tensor([[0.1, 0.1], [0.1, 0.1]])
    with torch.no_grad():
        d, g = distance_and_gradient(model, x, y)
    assert not d.requires_grad and not g.requires_grad
    d0, g0 = model.distance_and_gradient(x, y)
    torch.testing.assert_close(d, d0, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(g, g0, rtol=1e-5, atol=1e-6)
    assert d[1] == 0 and torch.all(g[1] == 0)


def test_bad_step_names_the_value():
    model = make(dim=2)
    x = torch.zeros(1, 2, dtype=torch.float64)
    with pytest.raises(cg.InputError, match="'fast'"):
        distance_and_gradient(model, x, x, "fast")
    with pytest.raises(cg.InputError, match="training_step"):
        cg.TrainConfig(training_step="fast")


def test_trainer_closed_form_and_autograd_train_the_same_field(domains):
    d = domains["non_convex"]
    data = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 10, np.random.default_rng(0))
    runs = {}
    for name in ("autograd", "closed_form"):
        config = cg.TrainConfig(seed=0, max_iterations=30, min_iterations=30, window=10,
                                training_step=name)
        runs[name] = cg.train_field(d, GOAL, cg.FixedData(data), config, progress=False)
    (fa, ra), (fc, rc) = runs["autograd"], runs["closed_form"]
    assert ra.iterations == rc.iterations == 30
    for k in ra.final_terms:  # float rounding only, accumulated over 30 Adam steps
        assert rc.final_terms[k] == pytest.approx(ra.final_terms[k], rel=1e-3, abs=1e-6)
    pts = d.sample_interior(50, np.random.default_rng(5))
    np.testing.assert_allclose(fc.distance(pts), fa.distance(pts), rtol=1e-3, atol=1e-4)


def test_inference_weights_follow_in_place_changes():
    """Queries without grad use cached float64 copies of float32 weights; an optimiser step,
    ``copy_`` or ``load_state_dict`` in place must not leave them stale."""
    model = make(dtype=torch.float32)
    x = torch.rand(5, 2, dtype=torch.float64)
    y = torch.zeros(5, 2, dtype=torch.float64)

    def fresh() -> torch.Tensor:  # the same float64 evaluation, from a new module (no cache)
        other = make(dtype=torch.float32)
        other.load_state_dict(model.state_dict())
        with torch.no_grad():
            return distance_and_gradient(other, x, y)[0]

    with torch.no_grad():
        before = distance_and_gradient(model, x, y)[0]
    torch.testing.assert_close(before, fresh(), rtol=0, atol=0)
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    distance_and_gradient(model, x.float(), y.float())[0].sum().backward()
    opt.step()
    with torch.no_grad():
        after_step = distance_and_gradient(model, x, y)[0]
        assert not torch.equal(after_step, before)
        torch.testing.assert_close(after_step, fresh(), rtol=0, atol=0)
        model.f.head.bias.copy_(model.f.head.bias + 1.0)
        torch.testing.assert_close(distance_and_gradient(model, x, y)[0], fresh(), rtol=0,
                                   atol=0)
        model.load_state_dict(make(dtype=torch.float32, seed=3).state_dict())
        torch.testing.assert_close(distance_and_gradient(model, x, y)[0], fresh(), rtol=0,
                                   atol=0)


@pytest.mark.parametrize("cls", [GeodesicModel, AdditiveModel, SpeedModel])
@pytest.mark.parametrize("dim, width, layers, n", [(2, 128, 5, 1), (7, 128, 5, 3), (3, 16, 1, 7)])
@pytest.mark.parametrize("features", [0, 8])
def test_goal_fold_gives_the_distance_and_gradient_of_the_full_pass(cls, dim, width, layers, n,
                                                                    features):
    """The goal and the bound normalisation folded into the first layer and the input
    gradient (both symmetric passes as interleaved rows) give the same d and ∇d; with a
    Fourier encoding (not linear: not folded) the frozen-goal path gives them too."""
    model = make(cls, dim, width=width, layers=layers, features=features)
    g = torch.Generator().manual_seed(4)
    x = torch.rand(n, dim, generator=g, dtype=torch.float64) * 4 - 1.5
    goal = torch.rand(dim, generator=g, dtype=torch.float64)
    with torch.no_grad():
        d0, g0 = distance_and_gradient(model, x, goal.expand_as(x))
        d1, g1 = goal_distance_and_gradient(model, x, goal)
    torch.testing.assert_close(d1, d0, rtol=0, atol=1e-12)
    torch.testing.assert_close(g1, g0, rtol=0, atol=1e-12)


def test_goal_fold_follows_the_goal_and_in_place_weight_changes():
    model = make(dtype=torch.float32)
    x = torch.rand(4, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(6))

    def both(goal):
        with torch.no_grad():
            return (goal_distance_and_gradient(model, x, goal)[0],
                    distance_and_gradient(model, x, goal.expand_as(x))[0])

    for goal in (torch.tensor([0.1, 0.2], dtype=torch.float64),
                 torch.tensor([-0.4, 0.3], dtype=torch.float64)):
        fold, full = both(goal)
        torch.testing.assert_close(fold, full, rtol=0, atol=1e-12)
    before = both(goal)[0]
    with torch.no_grad():
        model.f.input.weight.mul_(1.5)  # in place: the cached fold must be rebuilt
    fold, full = both(goal)
    assert not torch.allclose(fold, before)
    torch.testing.assert_close(fold, full, rtol=0, atol=1e-12)
