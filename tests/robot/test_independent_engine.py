"""Certified paths re-checked by an independent engine (issue 39): pybullet, with its own
kinematics and collision (tests/pybullet_reference.py), samples the neural raw descents, the
hybrid's repaired plans and OMPL's paths on the Panda, the UR5 and a MotionBenchMaker problem
at <= 1 mm of any link point's travel, and finds no link inside an obstacle deeper than the measured
distance margin (experiments/results/distance_margins.md: 1 µm). A straight segment through an
obstacle is found (the check can fail).

Two starts per robot. The fields are short trainings (300 iterations, 3 data paths stopped at
their first solution, not simplified: count-stopped, no wall-clock budget shapes them): most
raw descents stop short of the goal, and what the planner reports of them (the certified prefix)
is re-checked all the same; the hybrid then joins each to the goal. The hybrid's repair and the
OMPL paths are RRTConnect's first solutions (30 s caps they never come near), not simplified."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mbm_problems import MBM_PROBLEMS
from pybullet_reference import CUTOFF, PybulletScene
from robot_fixtures import CACHE_DIR

from cspace_geodesic.cli.app import main
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner
from cspace_geodesic.robot.segment_proof import CYLINDER_MARGIN, DISTANCE_MARGIN
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG, RobotDataConfig, train_robot

REPO = Path(__file__).resolve().parents[2]
MARGIN = max(DISTANCE_MARGIN, CYLINDER_MARGIN)
"""The measured distance margin (m, 1 µm): 10x the worst overstatement of coal's distances found
by experiments/trust/distance_margins.py, floored at 1 µm (test_distance_margins.py pins it)."""
DATA = RobotDataConfig(n_free=2000, n_boundary=1000, data=PathDataConfig(
    paths=3, planner="RRTConnect", budget=30.0, simplify=0.0, first_solution=True))
STARTS = 2


def mbm_box_toml(tmp: Path) -> Path:
    out = tmp / "box1.toml"
    problem = MBM_PROBLEMS / "box_panda"
    assert main(["import-moveit", str(problem / "scene0001.yaml"), "--request",
                 str(problem / "request0001.yaml"), "--robot",
                 str(REPO / "robots" / "panda_mbm.toml"), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module", params=["panda", "ur5", "mbm-box-0001"])
def paths(request, tmp_path_factory):
    """(robot name, pybullet scene, {kind: [path, ...]}) for one robot."""
    if request.param.startswith("mbm"):
        toml = mbm_box_toml(tmp_path_factory.mktemp("mbm"))
    else:
        toml = REPO / "robots" / f"{request.param}.toml"
    domain = CSpaceDomain.from_toml(toml)
    run = train_robot(domain, DATA, ROBOT_TRAIN_CONFIG.replace(
        seed=0, min_iterations=300, max_iterations=300, select_every=0), cache_dir=CACHE_DIR,
        progress=False)
    planner = NeuralPlanner(run.field, DescentConfig(repair_budget=30.0, repair_simplify=0.0))
    starts = domain.sample_interior(STARTS, np.random.default_rng(7))
    raw = [planner.plan(s) for s in starts]
    hybrid = [planner.plan_hybrid(s, raw=r) for s, r in zip(starts, raw, strict=True)]
    ompl = OmplPlanner(domain)
    oracle = [ompl.plan(s, domain.robot.goal, OmplConfig(planner="RRTConnect", budget=30.0,
                                                         simplify=0.0, seed=k))
              for k, s in enumerate(starts)]
    assert all(h.success for h in hybrid) and all(o.exact for o in oracle)
    scene = PybulletScene(domain.robot)
    yield request.param, scene, {"neural raw": [r.path for r in raw if len(r.path) > 1],
                                 "hybrid": [h.path for h in hybrid],
                                 "OMPL RRTConnect": [o.path for o in oracle]}
    scene.close()


@pytest.mark.slow
def test_no_certified_path_enters_an_obstacle_under_pybullet(paths):
    """Also prints, per robot and kind, the samples checked and the closest approach pybullet
    measured (``pytest -s``; docs/reproducibility.md quotes it)."""
    name, scene, kinds = paths
    checked = 0
    for kind, found in kinds.items():
        assert found, (name, kind)
        closest = [scene.closest_along(path) for path in found]
        checked += sum(c.samples for c in closest)
        for c in closest:
            assert c.distance >= -MARGIN, (name, kind, c)
        near = min(c.distance for c in closest)
        print(f"{name}: {kind}: {len(found)} paths, {sum(c.samples for c in closest)} samples, "
              f"closest approach {'>= ' if near >= CUTOFF else ''}{near * 1e3:.2f} mm")
    assert checked >= 100 * sum(len(v) for v in kinds.values())  # <= 1 mm apart, not waypoints


def test_a_path_pushed_through_an_obstacle_is_found():
    """The Panda's shelf scene: the straight segment from the slot goal to the first of 200
    random free configurations whose segment passes through an obstacle (coal, at 200
    points along it); pybullet finds a link more than 1 mm inside one of those obstacles."""
    domain = CSpaceDomain.from_toml(REPO / "robots" / "panda.toml")
    robot, goal = domain.robot, domain.robot.goal
    obstacles = {o.name for o in robot.config.obstacles}

    def hit(q: np.ndarray) -> set[str]:
        line = goal + np.linspace(0, 1, 200)[:, None] * (q - goal)
        return {b for p in line for _, b in robot.collision.colliding_pairs(p) if b in obstacles}

    free = domain.sample_interior(200, np.random.default_rng(0))
    cut, crossed = next((q, h) for q in free if (h := hit(q)))
    scene = PybulletScene(robot)
    try:
        closest = scene.closest_along(np.stack([goal, cut]))
    finally:
        scene.close()
    assert closest.distance < -1e-3 and closest.obstacle in crossed, (closest, crossed)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_the_engines_agree_on_random_configurations(name):
    """300 uniform configurations within the limits: where coal finds no link-obstacle pair
    in collision, pybullet finds no link inside an obstacle deeper than the margin; where coal
    finds one, pybullet measures that link within the margin of the obstacle. (Self-collisions
    are coal's alone: pybullet_reference does not re-check them.) Measured 2026-12-24 on 3000
    per robot: the same agreement, no exception."""
    domain = CSpaceDomain.from_toml(REPO / "robots" / f"{name}.toml")
    robot = domain.robot
    obstacles = {o.name for o in robot.config.obstacles}
    lo, hi = robot.limits
    qs = lo + np.random.default_rng(5).random((300, robot.dof)) * (hi - lo)
    scene = PybulletScene(robot)
    hits = 0
    try:
        for q in qs:
            pairs = [(a, b) for a, b in robot.collision.colliding_pairs(q) if b in obstacles]
            d, _, _ = scene.closest(q)
            if pairs:
                hits += 1
                assert d <= MARGIN, (q, pairs, d)
            else:
                assert d >= -MARGIN, (q, d)
    finally:
        scene.close()
    assert 0 < hits < len(qs)  # both cases occur


def test_a_wrist_turn_alone_is_sampled_by_the_reach_of_its_link():
    """The UR5's last joint turns its links about their own frame origin: no frame moves, yet
    the mesh's far points do. The samples must follow them (<= 1 mm of any point's travel):
    at least reach x angle / 1 mm of them."""
    robot = CSpaceDomain.from_toml(REPO / "robots" / "ur5.toml").robot
    scene = PybulletScene(robot)
    try:
        a = np.array(robot.config.named(robot.config.configurations[0][0]))
        b = a.copy()
        b[-1] += 1.0
        n = len(scene.samples(np.stack([a, b])))
        reach = max(scene.reach[link] for link, _, _ in scene.shapes
                    if link in ("wrist_3_link", "ee_link"))
    finally:
        scene.close()
    assert reach > 0.01 and n >= reach * 1.0 / 1e-3, (n, reach)


def test_an_obstacle_wholly_inside_a_link_mesh_is_a_penetration():
    """A 5 mm sphere at the centre of the Panda hand's mesh touches no triangle, so Bullet
    alone calls the pair apart; the containment test calls it inside."""
    import pybullet as pb

    robot = CSpaceDomain.from_toml(REPO / "robots" / "panda.toml").robot
    ready = np.array(robot.config.named("ready"))
    scene = PybulletScene(robot)
    try:
        scene.set(ready)
        hand = next(body for link, body, _ in scene.shapes if link == "panda_hand")
        lo, hi = pb.getAABB(hand, physicsClientId=scene.client)
        scene.add_obstacle("pebble", "sphere", (0.005,), (np.add(lo, hi) / 2).tolist())
        pebble = scene.obstacles[-1][1]
        assert not pb.getClosestPoints(hand, pebble, distance=0.0,
                                       physicsClientId=scene.client)  # Bullet: apart
        d, link, obstacle = scene.closest(ready)
    finally:
        scene.close()
    assert obstacle == "pebble" and link == "panda_hand" and d < 0, (d, link, obstacle)
