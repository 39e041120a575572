"""field/fused_inference.py: the compiled evaluator of a frozen field answers what torch's
autograd answers (float64), so does its numpy reference, a point's answer does not depend on the
points beside it, the Field's float64 answers come from it, and models it does not cover are
declined."""

import warnings

import numpy as np
import pytest
import torch

from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import FUSED_MAX_POINTS, Field
from cspace_geodesic.field.fused_inference import (
    BUILDS,
    fused_goal_evaluator,
    kernel_library,
    numpy_goal_evaluator,
)
from cspace_geodesic.field.model import GeodesicModel

needs_compiler = pytest.mark.skipif(kernel_library() is None,
                                    reason="no C compiler builds field/fused_kernel.c here")


def _model(dim: int, width: int = 32) -> tuple[GeodesicModel, np.ndarray]:
    torch.manual_seed(dim)
    bounds = np.stack([-np.arange(1, dim + 1) * 0.7, np.arange(1, dim + 1) * 1.1])
    model = GeodesicModel(bounds, width, 5).double()
    for p in model.f.parameters():  # away from the initial weights, so every layer counts
        p.data.add_(0.3 * torch.randn_like(p))
    return model, bounds


@pytest.mark.parametrize("make", [pytest.param(fused_goal_evaluator, marks=needs_compiler),
                                  numpy_goal_evaluator])
@pytest.mark.parametrize("dim", [2, 7])
def test_matches_autograd(make, dim):
    model, bounds = _model(dim)
    rng = np.random.default_rng(0)
    goal = rng.uniform(bounds[0], bounds[1])
    x = rng.uniform(bounds[0], bounds[1], size=(9, dim))
    x[0] = goal  # d = 0 at the goal, gradient by the subgradient convention
    d, g = make(model, goal)(x)
    xt = torch.tensor(x)
    dt, gt = model.distance_and_gradient(xt, torch.tensor(goal).expand_as(xt))
    np.testing.assert_allclose(d, dt.detach().numpy(), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(g[1:], gt.detach().numpy()[1:], rtol=1e-9, atol=1e-10)
    assert d[0] == 0


@needs_compiler
def test_a_point_answers_alone_as_in_a_crowd():
    """Each point's row is exactly its answer asked alone."""
    model, bounds = _model(7)
    rng = np.random.default_rng(1)
    goal = rng.uniform(bounds[0], bounds[1])
    x = rng.uniform(bounds[0], bounds[1], size=(300, 7))
    evaluate = fused_goal_evaluator(model, goal)
    d, g = evaluate(x)
    for k in (0, 1, 150, 299):
        dk, gk = evaluate(x[k:k + 1])
        assert d[k] == dk[0]
        np.testing.assert_array_equal(g[k], gk[0])


@needs_compiler
def test_field_float64_answers_come_from_it():
    """Field(x, float64=True) and Field.evaluator(float64=True) answer a descent's calls (at
    most FUSED_MAX_POINTS points) with the compiled path, larger calls with torch in float64:
    the two agree to rounding, and both are close to torch's float32 answer."""
    domain = load_domain("convex")
    torch.manual_seed(0)
    field = Field(GeodesicModel(domain.bounds, 32, 5), domain, np.array([0.1, 0.2]),
                  TrainConfig())
    x = domain.sample_interior(50, np.random.default_rng(2))
    d, g = fused_goal_evaluator(field.model, field.goal)(x)
    for answer in (lambda y: field(y, float64=True), field.evaluator(float64=True)):
        for k in range(0, FUSED_MAX_POINTS + 1):  # one call each, of 1 and 2 points
            dk, gk = answer(x[k:k + 1] if k < FUSED_MAX_POINTS else x[:FUSED_MAX_POINTS])
            n = len(dk)
            np.testing.assert_array_equal(dk, d[k:k + n] if n == 1 else d[:n])
            np.testing.assert_array_equal(gk, g[k:k + n] if n == 1 else g[:n])
        d_big, g_big = answer(x)
        d_torch, g_torch = field._torch_answer(field.goal, True)(x)
        np.testing.assert_array_equal(d_big, d_torch)
        np.testing.assert_array_equal(g_big, g_torch)
        np.testing.assert_allclose(d_big, d, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(g_big, g, rtol=1e-11, atol=1e-12)
    d32, g32 = field(x)
    np.testing.assert_allclose(d32, d, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(g32, g, rtol=1e-4, atol=1e-5)


@needs_compiler
def test_every_build_answers_alike():
    """The libmvec build (GELU's erf and exp two at a time) and the plain libm one agree to the
    last few bits, with each other and with the numpy reference; each build that links answers
    every point exactly as when it is asked alone (its AVX2 clone included)."""
    model, bounds = _model(7, width=128)
    rng = np.random.default_rng(3)
    goal = rng.uniform(bounds[0], bounds[1])
    x = rng.uniform(bounds[0], bounds[1], size=(64, 7))
    reference = numpy_goal_evaluator(model, goal)(x)
    answers = []
    for build in BUILDS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a build that does not link here: None
            library = kernel_library((build,))
        if library is None:
            continue
        evaluate = fused_goal_evaluator(model, goal, library)
        d, g = evaluate(x)
        d1, g1 = evaluate(x[5:6])
        assert d1[0] == d[5] and np.array_equal(g1[0], g[5])
        answers.append((d, g))
    assert answers, "no build of the kernel links"
    for d, g in answers:
        np.testing.assert_allclose(d, reference[0], rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(g, reference[1], rtol=1e-12, atol=1e-13)


def test_a_build_that_fails_falls_back_to_the_next(monkeypatch, tmp_path):
    """A first build that does not link (here: a library that does not exist) gives way to the
    plain one, without a warning."""
    monkeypatch.setenv("CSPACE_GEODESIC_CACHE", str(tmp_path / "cache"))
    if kernel_library(BUILDS[-1:]) is None:
        pytest.skip("no C compiler builds field/fused_kernel.c here")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        library = kernel_library(((("-DUSE_MVEC",), ("-lno-such-library", "-lm")),
                                  *BUILDS[-1:]))
    assert library is not None
    model, _ = _model(3)
    d, _ = fused_goal_evaluator(model, np.zeros(3), library)(np.ones((2, 3)))
    assert np.all(np.isfinite(d)) and np.all(d > 0)


@pytest.mark.parametrize("make", [fused_goal_evaluator, numpy_goal_evaluator])
def test_declines_what_it_does_not_cover(make):
    model = GeodesicModel(np.array([[-1.0, -1.0], [1.0, 1.0]]), 16, 3, features=4)
    assert make(model, np.zeros(2)) is None


@needs_compiler
def test_refuses_points_of_another_dimension():
    model, _ = _model(3)
    with pytest.raises(ValueError, match=r"expected \[N, 3\]"):
        fused_goal_evaluator(model, np.zeros(3))(np.zeros((2, 4)))


def test_without_a_compiler_it_declines_with_a_warning(monkeypatch, tmp_path):
    """No compiler and nothing cached: None and one warning naming the kernel; the Field then
    answers through torch."""
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("CSPACE_GEODESIC_CACHE", str(tmp_path / "cache"))
    kernel_library.cache_clear()
    try:
        with pytest.warns(UserWarning, match="fused_kernel.c could not be compiled"):
            assert kernel_library() is None
        model, _ = _model(2)
        assert fused_goal_evaluator(model, np.zeros(2)) is None
    finally:
        kernel_library.cache_clear()


@needs_compiler
def test_a_new_evaluator_sees_changed_weights():
    """The fold is cached while the weights stay the same; an optimiser-like in-place change
    makes the next evaluator answer with the new weights, as autograd does."""
    model, bounds = _model(3)
    goal = np.zeros(3)
    x = np.random.default_rng(3).uniform(bounds[0], bounds[1], size=(4, 3))
    before = fused_goal_evaluator(model, goal)(x)[0]
    with torch.no_grad():
        model.f.head.bias.add_(0.5)
    after = fused_goal_evaluator(model, goal)(x)[0]
    xt = torch.tensor(x)
    dt, _ = model.distance_and_gradient(xt, torch.tensor(goal).expand_as(xt))
    assert not np.allclose(before, after)
    np.testing.assert_allclose(after, dt.detach().numpy(), rtol=1e-10, atol=1e-12)
