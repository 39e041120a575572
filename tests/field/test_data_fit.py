"""The data-fit report: residuals against the labels, the held-out tuples, the warning."""

import json

import numpy as np
import pytest

import cspace_geodesic as cg
from cspace_geodesic.cli.app import main
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.goal_paths import PathDataConfig, held_out_config
from cspace_geodesic.field.data_fit import (
    DESCENT_DOUBT,
    DOUBT_FACTOR,
    FitReport,
    fit_of,
    model_fit,
)
from cspace_geodesic.training.polygon import held_out_size
from cspace_geodesic.training.trainer import seeded_model

GOAL = np.array([-0.5, 0.5])


def test_residuals_against_hand_computed_values():
    labels = Dataset(np.zeros((3, 2)), np.array([1.0, 2.0, 4.0]),
                     np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]))
    fit = fit_of(np.array([1.5, 2.0, 3.0]), np.array([[1.0, 0.0], [1.0, 0.0], [-2.0, 0.0]]),
                 labels)
    assert fit.mean_distance == pytest.approx(0.5) and fit.max_distance == pytest.approx(1.0)
    assert fit.mean_relative == pytest.approx((0.5 + 0 + 0.25) / 3)
    assert fit.mean_angle_deg == pytest.approx(90.0) and fit.max_angle_deg == pytest.approx(180)
    assert fit.label_mean == pytest.approx(7 / 3)


def test_model_fit_is_the_field_evaluated_on_the_tuples(domains):
    d = domains["non_convex"]
    labels = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 40,
                               np.random.default_rng(0))
    config = cg.TrainConfig(seed=2)
    model = seeded_model(d.bounds, config)
    field = cg.Field(model=model, domain=d, goal=GOAL, config=config)
    dist, grad = field(labels.points)
    expected = fit_of(dist, grad, labels)
    got = model_fit(model, labels, GOAL, chunk=7)  # chunks of 7: the same numbers
    assert got.mean_distance == pytest.approx(expected.mean_distance, rel=1e-5)
    assert got.mean_angle_deg == pytest.approx(expected.mean_angle_deg, rel=1e-4)


def test_doubtful_only_when_the_held_out_residual_is_large():
    def fit(rel: float) -> cg.DataFit:
        return cg.DataFit(10, rel, rel, rel, 1.0, 2.0, 1.0)
    assert not FitReport(fit(0.01), fit(DOUBT_FACTOR * 0.02 * 0.99), 0.02).doubtful
    report = FitReport(fit(0.01), fit(DOUBT_FACTOR * 0.02 * 1.01), 0.02)
    assert report.doubtful and "doubtful" in report.warning()
    assert FitReport(fit(0.5), None, 0.02).warning() is None  # nothing held out: no claim
    assert json.loads(json.dumps(report.to_json()))["doubtful"] is True


def test_measured_descents_decide_the_doubt():
    """Where the descent selection measured the field's descents, they decide: a large
    held-out residual with descents above ``DESCENT_DOUBT`` is not doubtful, a small one with
    descents below is."""
    def fit(rel: float) -> cg.DataFit:
        return cg.DataFit(10, rel, rel, rel, 1.0, 2.0, 1.0)
    big, small = fit(DOUBT_FACTOR * 0.02 * 2), fit(0.001)
    assert FitReport(fit(0.01), big, 0.02).doubtful  # no descents: the residual decides
    good = FitReport(fit(0.01), big, 0.02, (DESCENT_DOUBT + 0.02, 50))
    bad = FitReport(fit(0.01), small, 0.02, (DESCENT_DOUBT - 0.02, 50))
    assert not good.doubtful and good.warning() is None
    assert bad.doubtful and "50 validation descents" in bad.warning()
    assert "--hybrid" in bad.warning() and "validation descents" in bad.summary()
    assert json.loads(json.dumps(bad.to_json()))["descents"] == [DESCENT_DOUBT - 0.02, 50]


def test_held_out_tuples_are_drawn_besides_the_training_data(domains):
    config = cg.TrainConfig(seed=0, max_iterations=20, min_iterations=20)
    run = cg.train_polygon(domains["non_convex"], GOAL, 30, 0.0, config, progress=False)
    assert held_out_size(30) == 10 and held_out_size(300) == 30 and held_out_size(0) == 0
    assert len(run.dataset) == 30 and len(run.held_out) == 10
    assert not np.isin(run.held_out.points[:, 0], run.dataset.points[:, 0]).any()
    # the training data is what it was before held-out tuples existed (same generator)
    same = cg.sample_dataset(domains["non_convex"], run.reference, 30,
                             np.random.default_rng(np.random.SeedSequence([0, 0])))
    np.testing.assert_array_equal(run.dataset.points, same.points)
    assert run.fit.train.tuples == 30 and run.fit.held_out.tuples == 10


def test_held_out_paths_are_planned_besides_the_training_ones():
    config = PathDataConfig(paths=10, seed=3)
    held = held_out_config(config)
    assert held.paths == 1 and held.seed != config.seed and held.planner == config.planner
    assert held_out_config(PathDataConfig(paths=2)).paths == 1
    assert held_out_config(PathDataConfig(paths=40)).paths == 4


def test_train_reports_the_fit_and_warns_on_a_doubtful_field(tmp_path, capsys):
    out = tmp_path / "field"
    assert main(["train", "non_convex", "--goal", "-0.5,0.5", "--data", "20", "--seed", "0",
                 "--max-iterations", "5", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "data fit — trained on (20)" in captured.out and "held out (10)" in captured.out
    assert "warning: the field is doubtful" in captured.err  # 5 iterations fit nothing
    report = json.loads((out / "metrics.json").read_text())["data_fit"]
    assert report["doubtful"] and report["held_out"]["tuples"] == 10
    assert report["limit"] == pytest.approx(cg.TrainConfig().fit_tolerance)
