"""All-pairs mode: d(x, y) for any free goal, trained from paths between random free pairs."""

import json
from functools import cache

import numpy as np
import pytest
import torch
from robot_fixtures import CACHE_DIR, ROBOTS_DIR, robot_domain

from cspace_geodesic.cli.app import main
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import Dataset, add_noise
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.data.pair_paths import ompl_pair_data
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.field.closed_form import batch_distance_and_gradient
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference
from cspace_geodesic.samples.bank import load_or_create_bank
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.training.checkpoint import run_identity
from cspace_geodesic.training.robot import RobotDataConfig, train_robot
from cspace_geodesic.training.trainer import seeded_model, train_field

GOALS = {"reach_left": [2.4, -0.6], "folded_down": [-1.5, 2.0]}
PAIRS = PathDataConfig(paths=4, planner="RRTConnect", budget=30.0, simplify=0.0,
                       first_solution=True)
RUN = RobotDataConfig(n_free=2000, n_boundary=1000, data=PAIRS)
TRAIN = TrainConfig(seed=0, min_iterations=300, max_iterations=300, weight_soner=100.0,
                    all_pairs=True)


@cache
def pair_run():
    return train_robot(robot_domain("planar2"), RUN, TRAIN, cache_dir=CACHE_DIR, progress=False)


def test_all_pairs_training_cuts_the_error_for_two_goals():
    """300 iterations cut the mean |Δd| against FMM for both goals. By how much depends on the
    bank drawn: trained / untrained measured 0.716, 0.584, 0.800 (reach_left) and 0.261,
    0.254, 0.304 (folded_down) for bank seeds 0, 1, 2. Each goal must fall below 0.85, their
    mean below 0.6."""
    run = pair_run()
    ratios = []
    domain = run.field.domain
    untrained = Field(seeded_model(domain.bounds, TRAIN).eval(), domain, domain.robot.goal,
                      TRAIN)
    for name, goal in GOALS.items():
        grid = robot_fmm_reference(domain, np.array(goal), 64)
        before = fmm_metrics(untrained.for_goal(goal), grid).metrics.mean_abs_distance
        after = fmm_metrics(run.field.for_goal(goal), grid).metrics.mean_abs_distance
        assert after < 0.85 * before, (name, before, after)
        ratios.append(after / before)
    assert np.mean(ratios) < 0.6, ratios


def test_pair_paths_are_labelled_relative_to_their_own_goal():
    data = ompl_pair_data(robot_domain("planar2"), PAIRS, cache_dir=CACHE_DIR)
    ds = data.dataset
    assert data.n_paths == 4 and ds.goals is not None and ds.goals.shape == ds.points.shape
    np.testing.assert_allclose(np.linalg.norm(ds.gradient, axis=1), 1.0, atol=1e-9)
    ends = {tuple(p[-1]) for p in data.paths}
    assert len(ends) == 4 and {tuple(g) for g in ds.goals} == ends  # four different goals
    offset = 0
    for path, length in zip(data.paths, data.lengths, strict=True):
        own = np.all(ds.goals == path[-1], axis=1)
        n = int(own.sum())
        assert np.array_equal(np.flatnonzero(own), np.arange(offset, offset + n))
        d, g, x = ds.distance[own], ds.gradient[own], ds.points[own]
        np.testing.assert_allclose(d[0], length)  # the start: the whole path is left
        np.testing.assert_allclose(-np.diff(d), PAIRS.spacing, atol=1e-9)  # arc length left
        assert 0 < d[-1] <= PAIRS.spacing + 1e-9
        away = (x[-1] - path[-1]) / np.linalg.norm(x[-1] - path[-1])  # last segment
        np.testing.assert_allclose(g[-1], away, atol=1e-9)
        offset += n
    again = ompl_pair_data(robot_domain("planar2"), PAIRS, cache_dir=CACHE_DIR)
    assert again.from_cache and "-pairs-" in again.path.name
    np.testing.assert_array_equal(again.dataset.goals, ds.goals)


def test_dataset_goals_survive_save_load_noise_and_subsets(tmp_path):
    rng = np.random.default_rng(0)
    ds = Dataset(rng.normal(size=(5, 2)), rng.random(5), np.tile([1.0, 0.0], (5, 1)),
                 rng.normal(size=(5, 2)))
    ds.save(tmp_path / "d.npz")
    back = Dataset.load(tmp_path / "d.npz")
    np.testing.assert_array_equal(back.goals, ds.goals)
    np.testing.assert_array_equal(add_noise(ds, 0.1, rng).goals, ds.goals)
    np.testing.assert_array_equal(FixedData(ds).batch(3, rng).goals.shape, (3, 2))
    plain = Dataset(ds.points, ds.distance, ds.gradient)
    plain.save(tmp_path / "p.npz")
    assert Dataset.load(tmp_path / "p.npz").goals is None
    with pytest.raises(ValueError, match="goals"):
        Dataset(ds.points, ds.distance, ds.gradient, ds.goals[:3])


def test_per_point_goals_match_the_single_goal_and_autograd():
    model = seeded_model(np.array([[-3.0, -3.0], [3.0, 3.0]]), TrainConfig(width=16, layers=2))
    gen = torch.Generator().manual_seed(0)
    x, y = torch.randn(6, 2, generator=gen), torch.randn(6, 2, generator=gen)
    goal = torch.tensor([0.5, -0.5])
    single = batch_distance_and_gradient(model, goal, {"a": x})
    per = batch_distance_and_gradient(model, {"a": goal.expand_as(x)}, {"a": x})
    torch.testing.assert_close(single["a"], per["a"])
    mixed = batch_distance_and_gradient(model, {"a": y, "b": goal}, {"a": x, "b": x})
    auto = batch_distance_and_gradient(model, {"a": y, "b": goal}, {"a": x, "b": x},
                                       step="autograd")
    for k in ("a", "b"):
        torch.testing.assert_close(mixed[k], auto[k], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(mixed["b"], single["a"])
    ref_d, ref_g = model.distance_and_gradient(x, y)
    torch.testing.assert_close(mixed["a"][0], ref_d.detach(), rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(mixed["a"][1], ref_g.detach(), rtol=1e-4, atol=1e-5)


def test_field_save_load_keeps_the_all_pairs_flag(tmp_path):
    field = pair_run().field
    field.save(tmp_path / "f")
    assert json.loads((tmp_path / "f" / "model.json").read_text())["all_pairs"] is True
    back = Field.load(tmp_path / "f")
    assert back.all_pairs and np.allclose(back.goal, field.goal)
    q = np.array([[0.3, 0.4], [-1.0, 1.0]])
    np.testing.assert_allclose(back(q, goal=GOALS["folded_down"])[0],
                               field(q, goal=GOALS["folded_down"])[0], rtol=1e-6)
    goal_field = Field(field.model, field.domain, field.goal, TRAIN.replace(all_pairs=False))
    with pytest.raises(InputError, match="trained for the goal"):
        goal_field.for_goal(GOALS["folded_down"])


def test_run_identity_tells_all_pairs_from_goal_runs():
    domain = robot_domain("planar2")
    data = FixedData(Dataset(np.zeros((1, 2)), np.ones(1), np.array([[1.0, 0.0]])))
    goal = np.array(GOALS["reach_left"])
    a = run_identity(domain, goal, data, TRAIN)
    b = run_identity(domain, goal, data, TRAIN.replace(all_pairs=False))
    assert a != b and a["config"]["all_pairs"] is True and "all_pairs" not in b["config"]


def test_bad_all_pairs_configs_are_refused():
    with pytest.raises(InputError, match="all_pairs"):
        TrainConfig(all_pairs=True, curriculum_iterations=10)
    domain = robot_domain("planar2")
    bank = load_or_create_bank(domain, 2000, 1000, 0, CACHE_DIR, progress=False)
    plain = FixedData(Dataset(np.array([[0.3, 0.4]]), np.ones(1), np.array([[1.0, 0.0]])))
    with pytest.raises(InputError, match="own goals"):
        train_field(BankedDomain(domain, bank), domain.robot.goal, plain,
                    TRAIN.replace(min_iterations=2, max_iterations=2), progress=False)


def test_all_pairs_speed_model_trains():
    domain = robot_domain("planar2")
    bank = load_or_create_bank(domain, 2000, 1000, 0, CACHE_DIR, progress=False)
    data = ompl_pair_data(domain, PAIRS, cache_dir=CACHE_DIR)
    config = TRAIN.replace(method="speed", min_iterations=5, max_iterations=5)
    field, result = train_field(BankedDomain(domain, bank), domain.robot.goal,
                                FixedData(data.dataset), config, progress=False)
    assert result.iterations == 5 and np.isfinite(result.final_loss) and field.all_pairs


CLI_TRAIN = ["--all-pairs", "--paths", "3", "--path-planner", "RRTConnect", "--path-budget",
             "0.5", "--first-solution", "--free", "2000", "--boundary", "1000",
             "--max-iterations", "100", "--seed", "0", "--cache-dir", str(CACHE_DIR), "--quiet"]


def run_fails(argv, capsys, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_cli_all_pairs_round_trip(tmp_path, capsys):
    out = tmp_path / "planar2"
    assert main(["train", str(ROBOTS_DIR / "planar2.toml"), *CLI_TRAIN, "--out", str(out)]) == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["all_pairs"] is True and meta["config"]["all_pairs"] is True
    assert Dataset.load(out / "data.npz").goals is not None
    path = tmp_path / "p.npz"
    rc = main(["plan", str(out), "--start", "-1.4,1.9", "--goal", "folded_down", "--hybrid",
               "--out", str(path)])
    assert rc == 0, capsys.readouterr()
    with np.load(path) as z:
        assert bool(z["success"])
        np.testing.assert_allclose(z["path"][-1], GOALS["folded_down"])
    # bad input: a goal in collision, a polygon domain, a goal outside the limits
    run_fails(["plan", str(out), "--start", "-1.4,1.9", "--goal", "0.5,0.5", "--out",
               str(tmp_path / "bad.npz")], capsys, "is not free")
    assert not (tmp_path / "bad.npz").exists()
    run_fails(["train", "convex", "--goal", "0,0", "--all-pairs", "--out",
               str(tmp_path / "sq")], capsys, "--all-pairs is for robot configs")
    run_fails(["train", str(ROBOTS_DIR / "planar2.toml"), *CLI_TRAIN, "--goal", "9,9",
               "--out", str(tmp_path / "g")], capsys, "--goal")
    assert not (tmp_path / "sq").exists() and not (tmp_path / "g").exists()
