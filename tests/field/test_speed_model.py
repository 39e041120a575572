"""The NTField speed-model baseline: parametrisation, speed target, training, persistence."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cspace_geodesic import Field, InputError, TrainConfig, load_domain
from cspace_geodesic.field.methods import field_method
from cspace_geodesic.field.speed_model import SpeedModel, SpeedTarget, speed_eikonal_loss
from cspace_geodesic.training.polygon import train_polygon

SQUARE = np.array([[-1.0, -1.0], [1.0, 1.0]])


def test_speed_target_is_the_papers_clip() -> None:
    target = SpeedTarget(s_const=1.0, d_min=0.1, d_max=0.2)
    c = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.7, np.inf])
    np.testing.assert_allclose(target(c), [0.5, 0.5, 0.5, 0.75, 1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="d_min < d_max"):
        SpeedTarget(d_min=0.3, d_max=0.2)


def test_travel_time_is_symmetric_zero_on_the_diagonal_and_factorised() -> None:
    torch.manual_seed(0)
    model = SpeedModel(SQUARE)
    x, y = torch.rand(64, 2) * 2 - 1, torch.rand(64, 2) * 2 - 1
    torch.testing.assert_close(model(x, y), model(y, x))
    assert torch.all(model(x, x) == 0)
    tau = model.symmetric_f(x, y)
    torch.testing.assert_close(model(x, y),
                               torch.log(tau) ** 2 * torch.linalg.vector_norm(x - y, dim=1))


def test_speed_loss_is_the_eikonal_residual_scaled_by_the_speed() -> None:
    grad = torch.tensor([[2.0, 0.0], [0.0, 1.0]])
    speed = torch.tensor([0.5, 1.0])
    assert float(speed_eikonal_loss(grad, speed)) == 0.0
    assert float(speed_eikonal_loss(grad, torch.ones(2))) == pytest.approx(0.5)


def test_polygon_obstacle_distance_is_the_distance_to_the_boundary() -> None:
    domain = load_domain("non_simply_connected")
    x = domain.sample_interior(50, np.random.default_rng(0))
    np.testing.assert_allclose(domain.obstacle_distance(x), domain.distance_to_boundary(x))


def test_unknown_method_is_named() -> None:
    with pytest.raises(InputError, match="'method'"):
        TrainConfig(method="ntfield")
    with pytest.raises(InputError, match="unknown field method"):
        field_method("ntfield")


def test_short_speed_training_learns_and_round_trips(tmp_path) -> None:
    """A short physics-only run on the square: the speed residual falls several-fold, and the
    saved field loads back as a speed model giving the same travel times."""
    torch.set_num_threads(1)
    domain = load_domain("convex")
    config = TrainConfig(method="speed", seed=0, min_iterations=300, max_iterations=300)
    run = train_polygon(domain, np.array([-0.5, 0.5]), 0, 0.0, config, progress=False)
    assert isinstance(run.field.model, SpeedModel)
    assert "soner" not in run.result.final_terms or run.result.final_terms["soner"] == 0.0
    x = domain.sample_interior(512, np.random.default_rng(1))
    _, g = run.field(x)
    speed = SpeedTarget()(domain.obstacle_distance(x))
    residual = np.mean((speed * np.linalg.norm(g, axis=1) - 1) ** 2)
    fresh = Field(field_method("speed").model_class(domain.bounds), domain, run.field.goal, config)
    _, g0 = fresh(x)
    residual0 = np.mean((speed * np.linalg.norm(g0, axis=1) - 1) ** 2)
    assert residual < residual0 / 5
    run.field.save(tmp_path)
    loaded = Field.load(tmp_path)
    assert isinstance(loaded.model, SpeedModel)
    np.testing.assert_allclose(loaded.distance(x), run.field.distance(x), rtol=1e-6)


def test_cli_trains_and_queries_a_speed_field(tmp_path) -> None:
    from cspace_geodesic.cli.app import main

    out = tmp_path / "speed"
    assert main(["train", "convex", "--goal", "-0.5,0.5", "--method", "speed",
                 "--max-iterations", "30", "--out", str(out), "--quiet"]) == 0
    loaded = Field.load(out)
    assert isinstance(loaded.model, SpeedModel) and loaded.config.method == "speed"
    np.save(tmp_path / "p.npy", np.array([[0.5, 0.5], [-0.9, -0.9]]))
    assert main(["query", str(out), str(tmp_path / "p.npy"), "--out",
                 str(tmp_path / "q.npz")]) == 0
