"""Shared, cached robot domains for the robot tests (building the Panda takes ~0.2 s)."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from dataclasses import replace
from functools import cache
from pathlib import Path

import torch

from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.training.robot import (
    ROBOT_TRAIN_CONFIG,
    RobotDataConfig,
    RobotRun,
    train_robot,
)

ROBOTS_DIR = Path(__file__).resolve().parents[1] / "robots"
ROBOT_NAMES = ("planar2", "panda", "ur5")
torch.set_num_threads(1)


@cache
def robot_domain(name: str) -> CSpaceDomain:
    return CSpaceDomain.from_toml(ROBOTS_DIR / f"{name}.toml")


CACHE_DIR = Path(tempfile.mkdtemp(prefix="cspace-geodesic-test-cache-"))
"""Banks and OMPL paths of the test runs (one folder per test session, removed at exit)."""
atexit.register(shutil.rmtree, CACHE_DIR, True)

SMALL_RUN = RobotDataConfig(n_free=3000, n_boundary=1500, data=PathDataConfig(paths=6))
"""A planar2 run that trains in seconds. Its data paths come from the lazy roadmap, the
default, whose search and shortcuts stop on counts (nodes, rounds): what a test trains on is
the same on any machine and under any load (issue 39; OMPL's simplifier runs for seconds)."""

FIRST_SOLUTION_RUN = RobotDataConfig(n_free=3000, n_boundary=1500, data=PathDataConfig(
    paths=6, planner="RRTConnect", budget=30.0, simplify=0.0, first_solution=True))
"""``SMALL_RUN`` with RRTConnect's first solutions, not simplified, as the data paths: stopped
on the solution (30 s is a cap planar2 never comes near; RRTConnect solves it in ms), so
count-stopped as well."""


@cache
def planar2_run(iterations: int = 600) -> RobotRun:
    """A short planar2 training (banks and paths cached in ``CACHE_DIR``)."""
    return train_robot(robot_domain("planar2"), SMALL_RUN,
                       TrainConfig(seed=0, min_iterations=iterations, max_iterations=iterations),
                       cache_dir=CACHE_DIR, progress=False)


@cache
def planar2_default_run(iterations: int = 600, bank_seed: int = 0) -> RobotRun:
    """A planar2 run with the robot training defaults (``ROBOT_TRAIN_CONFIG``: Soner weight
    100), what ``train ROBOT.toml`` uses, on ``FIRST_SOLUTION_RUN``'s data; ``bank_seed`` draws
    another bank."""
    from cspace_geodesic.planning.descent_check import validator_for

    domain = robot_domain("planar2")
    config = ROBOT_TRAIN_CONFIG.replace(seed=0, min_iterations=iterations,
                                        max_iterations=iterations)
    return train_robot(domain, replace(FIRST_SOLUTION_RUN, bank_seed=bank_seed), config,
                       cache_dir=CACHE_DIR, progress=False,
                       validator=validator_for(domain, domain.robot.goal, config))
