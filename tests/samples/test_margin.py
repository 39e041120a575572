"""The margin lever: boundary points moved onto the shrunk boundary, data inside it dropped."""

import numpy as np
import pytest
from robot_fixtures import CACHE_DIR, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.margin_data import drop_within_margin
from cspace_geodesic.samples.bank import load_or_create_bank
from cspace_geodesic.samples.margin import (
    MarginConfig,
    PairMargin,
    margin_at,
    scene_clearance,
    shrink_bank,
)


def test_margin_tapers_to_half_the_goal_clearance():
    goal = np.zeros(2)
    config = MarginConfig(delta=0.04, taper=0.5)
    q = np.array([[0.0, 0.0], [0.25, 0.0], [0.5, 0.0], [2.0, 0.0]])
    np.testing.assert_allclose(margin_at(q, goal, config, goal_clearance=0.02),
                               [0.01, 0.025, 0.04, 0.04])
    np.testing.assert_allclose(margin_at(q, goal, config, goal_clearance=1.0), 0.04)
    with pytest.raises(InputError, match="delta"):
        MarginConfig(delta=0.0)


def test_shrunk_bank_points_have_the_margin():
    dom = robot_domain("planar2")
    goal = dom.robot.goal
    bank = load_or_create_bank(dom, 300, 400, cache_dir=CACHE_DIR, progress=False)
    config = MarginConfig(delta=0.05)
    shrunk = shrink_bank(dom, bank, goal, config, progress=False)
    obstacle = ~shrunk.on_limits
    assert obstacle.sum() > 50
    want = margin_at(shrunk.boundary[obstacle], goal, config,
                     float(scene_clearance(dom, goal[None])[0]))
    have = scene_clearance(dom, shrunk.boundary[obstacle])
    before = scene_clearance(dom, bank.boundary[~bank.on_limits])
    assert np.median(before) < 1e-3  # the bank's own points touch the obstacles
    assert np.all(have >= 0.5 * want - 1e-9)
    assert np.median(np.abs(have - want) / want) < 0.2  # first order is close on planar2
    np.testing.assert_allclose(np.linalg.norm(shrunk.normals, axis=1), 1.0)
    limits = bank.on_limits  # joint limits are exact: their points do not move
    np.testing.assert_array_equal(shrunk.boundary[limits], bank.boundary[limits])
    again = shrink_bank(dom, bank, goal, config, progress=False)
    assert again.from_cache and np.array_equal(again.boundary, shrunk.boundary)


def test_data_inside_the_margin_is_dropped():
    dom = robot_domain("planar2")
    goal = dom.robot.goal
    bank = load_or_create_bank(dom, 300, 400, cache_dir=CACHE_DIR, progress=False)
    points = np.concatenate([bank.free[:100], bank.boundary[~bank.on_limits][:100]])
    data = Dataset(points, np.ones(len(points)), np.tile([1.0, 0.0], (len(points), 1)))
    config = MarginConfig(delta=0.05)
    kept = drop_within_margin(dom, data, goal, config)
    clearance = scene_clearance(dom, points)
    want = margin_at(points, goal, config, float(scene_clearance(dom, goal[None])[0]))
    assert len(kept) == int((clearance >= want).sum())
    assert 0 < len(kept) < len(points)
    assert np.all(scene_clearance(dom, kept.points) >= margin_at(
        kept.points, goal, config, float(scene_clearance(dom, goal[None])[0])))


def test_margin_is_the_clearance_to_the_scene():
    """The UR5's wrist and flange are 2 cm apart everywhere: a margin on self pairs would drop
    every data tuple (it did: raw success 71% -> 42%, self-consistency 0%)."""
    dom = robot_domain("ur5")
    q = dom.sample_interior(20, np.random.default_rng(4))
    full = dom.robot.collision.clearance(q)
    scene = dom.robot.collision.clearance(q, scene_only=True)
    assert full.other_is_link.mean() > 0.5 and not scene.other_is_link.any()
    assert np.all(scene.distance >= full.distance - 1e-12)
    np.testing.assert_allclose(scene_clearance(dom, q), scene.distance)


def test_pair_margins_are_capped_by_each_pairs_typical_distance():
    """The UR5's shoulder is a constant 2.9 cm above its table: a 3 cm margin on the clearance
    to the scene would exclude every configuration, the per-pair margin caps that pair."""
    dom = robot_domain("ur5")
    goal = dom.robot.goal
    pairs = PairMargin(dom, goal, MarginConfig(delta=0.03, pair_quantile=0.05), samples=60)
    assert pairs.delta.min() < 0.02 and pairs.delta.max() == pytest.approx(0.03)
    assert np.all(pairs.floor <= pairs.delta)
    q = dom.sample_interior(40, np.random.default_rng(5))
    exact = pairs.distances(q)
    np.testing.assert_array_equal(exact >= pairs.at(q),
                                  pairs.distances(q, pairs.at(q)) >= pairs.at(q))
    assert pairs.satisfied(q).mean() > 0.3
    assert (scene_clearance(dom, q) >= 0.03).mean() == 0.0
    with pytest.raises(InputError, match="pair_quantile"):
        MarginConfig(pair_quantile=1.0)


def test_shrunk_bank_with_pair_margins_keeps_every_pair_apart():
    dom = robot_domain("planar2")
    goal = dom.robot.goal
    bank = load_or_create_bank(dom, 300, 400, cache_dir=CACHE_DIR, progress=False)
    config = MarginConfig(delta=0.05, pair_quantile=0.05)
    shrunk = shrink_bank(dom, bank, goal, config, progress=False)
    pairs = PairMargin(dom, goal, config)
    assert pairs.satisfied(shrunk.boundary[~shrunk.on_limits], 0.5).all()
    data = Dataset(bank.free, np.ones(len(bank.free)), np.zeros_like(bank.free))
    kept = drop_within_margin(dom, data, goal, config)
    assert 0 < len(kept) < len(data) and pairs.satisfied(kept.points).all()
