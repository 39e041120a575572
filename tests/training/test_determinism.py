"""The same command with the same seed gives the same numbers on the same machine: a short 2D
training (CLI, every random consumer on: data, noise, curriculum, adaptive sampling) and the OMPL
data generation (OMPL's RNG seeded per query). Across processes: test_checkpoint.py's resumed
run matches an in-process one bit for bit."""

import json
from dataclasses import replace

import numpy as np
import torch
from robot_fixtures import robot_domain

from cspace_geodesic.cli.app import main
from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data

CONFIG = """[train]
min_iterations = 80
max_iterations = 80
window = 20
width = 32
layers = 2
batch_interior = 64
batch_boundary = 64
curriculum_iterations = 30
curriculum_metric = "euclidean"
adaptive_fraction = 0.25
data_placement = "farthest"
"""


def train(tmp_path, name: str, seed: str) -> tuple[dict, dict]:
    out = tmp_path / name
    (tmp_path / "train.toml").write_text(CONFIG)
    assert main(["train", "non_convex", "--goal", "-0.5,0.5", "--data", "10", "--noise", "0.1",
                 "--seed", seed, "--config", str(tmp_path / "train.toml"), "--out", str(out),
                 "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("seconds", "iterations_per_second"):
        metrics["train"].pop(key)
    return metrics, torch.load(out / "model.pt", weights_only=True)


def test_same_command_same_metrics_and_weights(tmp_path):
    first, w1 = train(tmp_path, "a", "5")
    second, w2 = train(tmp_path, "b", "5")
    assert first == second
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    with np.load(tmp_path / "a" / "data.npz") as a, np.load(tmp_path / "b" / "data.npz") as b:
        assert all(np.array_equal(a[k], b[k]) for k in a.files)


def test_ompl_data_generation_is_repeatable(tmp_path):
    """First-solution planning with OMPL's RNG seeded per query repeats exactly. Without
    simplification: OMPL's simplifier runs under a time budget, and on a loaded machine a
    budget it hits gives timing-dependent paths (measured: 0.2 s differed in 1 of 3 runs)."""
    domain = robot_domain("planar2")
    config = PathDataConfig(paths=3, planner="RRTConnect", budget=5.0, simplify=0.0,
                            first_solution=True, seed=21)
    runs = [ompl_path_data(domain, None, config, use_cache=False) for _ in range(2)]
    assert not any(r.from_cache for r in runs)
    assert [len(p) for p in runs[0].paths] == [len(p) for p in runs[1].paths]
    for p, q in zip(runs[0].paths, runs[1].paths, strict=True):
        np.testing.assert_array_equal(p, q)
    np.testing.assert_array_equal(runs[0].dataset.distance, runs[1].dataset.distance)
    other = ompl_path_data(domain, None, replace(config, seed=22), use_cache=False)
    assert not np.array_equal(np.concatenate(other.paths), np.concatenate(runs[0].paths))
