"""A saved robot run read back for fine-tuning: its configuration, data and training domain."""

from __future__ import annotations

import json
from dataclasses import asdict, replace

import numpy as np
import pytest
from robot_fixtures import CACHE_DIR, SMALL_RUN, robot_domain

from cspace_geodesic.core.dataclass_json import dataclass_from_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.goal_graph import GoalGraphConfig
from cspace_geodesic.data.goal_paths import shell_paths_config
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.samples.goal_region import GoalRegionConfig
from cspace_geodesic.samples.margin import MarginConfig
from cspace_geodesic.training.robot import RobotDataConfig, train_robot
from cspace_geodesic.training.run_folder import load_run_folder

LEVERS = replace(SMALL_RUN, region=GoalRegionConfig(radii=(0.5,), n_free=200, n_boundary=100))


def test_robot_config_reads_back_from_its_json():
    config = replace(LEVERS, margin=MarginConfig(), shell=shell_paths_config(4, 1),
                     limit_soner=False, goal_graph=GoalGraphConfig(nodes=50, seed=3))
    text = json.dumps(asdict(config))
    assert dataclass_from_json(RobotDataConfig, json.loads(text), "t") == config
    assert dataclass_from_json(RobotDataConfig, {}, "t") == RobotDataConfig()


@pytest.mark.parametrize("values, message", [
    ({"n_free": 1.5}, "field 'n_free' must be int"),
    ({"region": 3}, "field 'region' must be GoalRegionConfig or null"),
    ({"data": {"planner": 7}}, "t.data: field 'planner' must be str"),
    ({"data": {"paths": -1}}, "t.data: number of OMPL paths"),
    ({"typo": 1}, "unknown field(s) ['typo']"),
    ([], "expected a table of RobotDataConfig fields"),
])
def test_a_bad_robot_config_names_the_field(values, message):
    with pytest.raises(InputError) as err:
        dataclass_from_json(RobotDataConfig, values, "t")
    assert message in str(err.value)


def test_a_saved_run_rebuilds_its_training_domain(tmp_path):
    run = train_robot(robot_domain("planar2"), LEVERS,
                      TrainConfig(seed=0, min_iterations=2, max_iterations=2),
                      cache_dir=CACHE_DIR, progress=False)
    run.save(tmp_path, LEVERS)
    saved = load_run_folder(tmp_path)
    assert saved.config == LEVERS
    np.testing.assert_array_equal(saved.dataset.points, run.data.dataset.points)
    rebuilt, trained = saved.training_domain(CACHE_DIR, progress=False), run.training_domain
    np.testing.assert_array_equal(rebuilt.bank.free, trained.bank.free)
    np.testing.assert_array_equal(rebuilt.bank.normals, trained.bank.normals)
    assert [s for _, s in rebuilt.regions] == [s for _, s in trained.regions] == [0.5]
    np.testing.assert_array_equal(rebuilt.regions[0][0].free, trained.regions[0][0].free)


def test_a_saved_run_keeps_its_goal_graph_labels(tmp_path):
    """data.npz holds what the field was trained on: the paths' tuples, then the goal graph's
    distance-only labels (gradient NaN), so fine-tuning a saved run keeps both."""
    config = replace(SMALL_RUN, goal_graph=GoalGraphConfig(nodes=120, radius=1.0))
    run = train_robot(robot_domain("planar2"), config,
                      TrainConfig(seed=0, min_iterations=2, max_iterations=2),
                      cache_dir=CACHE_DIR, progress=False)
    assert run.labels is not None and 100 < len(run.labels) <= 120
    assert np.isnan(run.labels.gradient).all()
    run.save(tmp_path, config)
    saved = load_run_folder(tmp_path)
    n = len(run.data.dataset)
    assert len(saved.dataset) == n + len(run.labels)
    np.testing.assert_array_equal(saved.dataset.distance[n:], run.labels.distance)
    assert np.isfinite(saved.dataset.gradient[:n]).all()
    summary = json.loads((tmp_path / "train.json").read_text())
    assert summary["data"]["goal_graph_labels"] == len(run.labels)
    assert summary["robot_config"]["goal_graph"]["nodes"] == 120
