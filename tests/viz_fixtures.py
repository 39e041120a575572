"""Small trained fields for the viewer tests, built once per test session (a few seconds)."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from functools import cache
from pathlib import Path

import numpy as np
import torch
from robot_fixtures import CACHE_DIR, robot_domain

from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.training.polygon import train_polygon
from cspace_geodesic.training.robot import RobotDataConfig, train_robot

FIELDS_DIR = Path(tempfile.mkdtemp(prefix="cspace-geodesic-viz-fields-"))
atexit.register(shutil.rmtree, FIELDS_DIR, True)
TINY = TrainConfig(seed=0, min_iterations=40, max_iterations=40)
"""Enough iterations for a field to be a field; the viewers do not need a good one."""


@cache
def planar2_dir() -> Path:
    """A planar2 field trained for 40 iterations on 2 OMPL paths (model, data, paths)."""
    config = RobotDataConfig(n_free=1000, n_boundary=500, data=PathDataConfig(
        paths=2, planner="RRTConnect", budget=30.0, simplify=0.0, first_solution=True))
    run = train_robot(robot_domain("planar2"), config, TINY, cache_dir=CACHE_DIR,
                      progress=False)
    out = FIELDS_DIR / "planar2"
    run.save(out, config)
    return out


@cache
def polygon_dir() -> Path:
    """A non_convex field trained for 40 iterations with 5 exact data points."""
    domain = load_domain("non_convex")
    run = train_polygon(domain, np.array([-0.5, 0.5]), 5, 0.0, TINY, progress=False)
    out = FIELDS_DIR / "non_convex"
    run.field.save(out)
    run.dataset.save(out / "data.npz")
    return out


@cache
def panda_dir() -> Path:
    """An untrained (initial weights, seed 0) Panda field saved like a trained one: what the
    Panda tests need is the robot and a checkpoint that loads, not a good field."""
    domain = robot_domain("panda")
    torch.manual_seed(0)
    field = Field(GeodesicModel(domain.bounds, 128, 5), domain, domain.robot.goal, TINY)
    out = FIELDS_DIR / "panda"
    field.save(out, extra={"robot_hash": domain_hash(domain)})
    return out
