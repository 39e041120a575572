"""What the solids cost: one state check (``PinocchioScene.collides``) with the containment test
of closed non-convex meshes (robot/containment.py, the default) and without it (coal alone:
the check before the solids), per robot, on 500 free configurations (rejection-sampled, seed 0)
and 500 uniform random ones; with how many the test alone finds colliding."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from cspace_geodesic.domains.cspace import CSpaceDomain

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = 500


@cache
def scene_and_sets(robot: str) -> tuple:
    domain = CSpaceDomain.from_toml(ROOT / "robots" / f"{robot}.toml")
    rng = np.random.default_rng(0)
    lo, hi = domain.bounds
    sets = {"free": domain.sample_interior(CONFIGS, rng),
            "random": rng.uniform(lo, hi, (CONFIGS, len(lo)))}
    scene = domain.robot.collision.pinocchio
    return scene, scene.containment, sets


def check(robot: str, configs: str, with_test: bool) -> np.ndarray:
    scene, test, sets = scene_and_sets(robot)
    scene.containment = test if with_test else None
    try:
        return np.array([scene.collides(q) for q in sets[configs]])
    finally:
        scene.containment = test


@pytest.mark.parametrize("configs", ["free", "random"])
@pytest.mark.parametrize("robot", ["ur5", "panda"])
@pytest.mark.parametrize("name", ["with the test", "without (coal alone)"])
def bench_state_check(benchmark, robot: str, configs: str, name: str) -> None:
    benchmark.group = f"{robot}: {CONFIGS} {configs} configurations checked"
    hits = benchmark.pedantic(check, (robot, configs, name == "with the test"), rounds=20)
    only_test = hits & ~check(robot, configs, False)
    test = scene_and_sets(robot)[1]
    benchmark.extra_info.update({
        "candidate (shape, mesh) triples": 0 if test is None else len(test.pair),
        "colliding only by the test": int(only_test.sum())})
