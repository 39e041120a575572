"""Goal-region banks, their share of the batches, shell data paths and ray boundary points."""

import numpy as np
import pytest
from robot_fixtures import CACHE_DIR, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.goal_paths import PathDataConfig, merge_path_data, ompl_path_data
from cspace_geodesic.samples.bank import load_or_create_bank
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.samples.goal_region import GoalRegionConfig, goal_region_banks, sample_ball


def test_ball_samples_are_free_and_within_the_radius():
    dom = robot_domain("planar2")
    goal = dom.robot.goal
    pts = sample_ball(dom, goal, 0.4, 300, np.random.default_rng(0))
    assert pts.shape == (300, 2)
    assert np.all(np.linalg.norm(pts - goal, axis=1) <= 0.4 + 1e-12)
    assert dom.contains(pts).all()


def test_region_banks_cluster_at_the_goal_and_are_cached():
    dom = robot_domain("planar2")
    goal = dom.robot.goal
    config = GoalRegionConfig(radii=(0.3, 1.0), n_free=200, n_boundary=100)
    banks = goal_region_banks(dom, goal, config, cache_dir=CACHE_DIR, progress=False)
    for bank, r in zip(banks, config.radii, strict=True):
        assert np.linalg.norm(bank.free - goal, axis=1).max() <= r + 1e-12
        assert bank.boundary.shape == bank.normals.shape == (100, 2)
        assert np.allclose(np.linalg.norm(bank.normals, axis=1), 1.0)
        assert dom.contains(bank.boundary).all()  # every boundary point was checked free
    again = goal_region_banks(dom, goal, config, cache_dir=CACHE_DIR, progress=False)
    assert all(b.from_cache for b in again)
    assert np.array_equal(again[0].free, banks[0].free)
    uniform = load_or_create_bank(dom, 200, 100, cache_dir=CACHE_DIR, progress=False)
    assert banks[0].path != banks[1].path != uniform.path  # region and radius are in the key
    near = np.linalg.norm(uniform.free - goal, axis=1) <= 0.3
    assert near.mean() < 0.2  # what the region bank is for: the uniform one rarely gets there


def test_banked_domain_draws_each_region_its_share():
    dom = robot_domain("planar2")
    goal = dom.robot.goal
    uniform = load_or_create_bank(dom, 200, 100, cache_dir=CACHE_DIR, progress=False)
    (region,) = goal_region_banks(dom, goal, GoalRegionConfig(radii=(0.3,), n_free=200,
                                                              n_boundary=100),
                                  cache_dir=CACHE_DIR, progress=False)
    banked = BankedDomain(dom, uniform, [(region, 0.5)])
    x = banked.sample_interior(400, np.random.default_rng(1))
    xb, nb = banked.sample_boundary(400, np.random.default_rng(2))
    assert x.shape == xb.shape == nb.shape == (400, 2)
    from_region = np.isin(x.view([("", x.dtype)] * 2), region.free.view([("", x.dtype)] * 2))
    assert from_region.sum() == 200
    plain = BankedDomain(dom, uniform)
    assert np.array_equal(plain.sample_interior(50, np.random.default_rng(3)),
                          uniform.free[np.random.default_rng(3).integers(0, 200, size=50)])
    with pytest.raises(ValueError, match="shares"):
        BankedDomain(dom, uniform, [(region, 0.6), (region, 0.5)])


@pytest.mark.parametrize("kwargs, message", [
    ({"radii": ()}, "radii"), ({"radii": (0.5, -1.0)}, "radii"), ({"n_free": 0}, "n_free"),
    ({"share": 1.0}, "share"), ({"share": 0.0}, "share")])
def test_bad_region_config_is_a_clear_error(kwargs, message):
    with pytest.raises(InputError, match=message):
        GoalRegionConfig(**kwargs)


def test_shell_paths_start_in_the_shell_and_merge():
    dom = robot_domain("planar2")
    goal = dom.robot.goal
    shell = PathDataConfig(paths=4, planner="RRTConnect", budget=30.0, simplify=0.0,
                           shell=(0.3, 0.8))
    data = ompl_path_data(dom, goal, shell, cache_dir=CACHE_DIR)
    gaps = [np.linalg.norm(p[0] - goal) for p in data.paths]
    assert len(gaps) == 4 and all(0.3 - 1e-9 <= g <= 0.8 + 1e-9 for g in gaps)
    assert all(np.allclose(p[-1], goal) for p in data.paths)
    main = ompl_path_data(dom, goal, PathDataConfig(paths=2, planner="RRTConnect", budget=30.0,
                                                    simplify=0.0), cache_dir=CACHE_DIR)
    merged = merge_path_data([main, data])
    assert merged.n_paths == 6 and merged.n_points == main.n_points + data.n_points
    assert np.array_equal(merged.paths[0], main.paths[0])
    with pytest.raises(InputError, match="shell"):
        PathDataConfig(shell=(0.8, 0.3))
