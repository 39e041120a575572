"""A robot's prior field for warm starts (issue 42, item 3): trained once per robot, fine-tuned
per scene and goal.

The prior is an all-pairs field d(x, y) of the robot *without its scene* (its joint limits and
self-collisions only), trained by the physics alone (Eikonal and Soner, no OMPL data: without
obstacles the geodesic is nearly the straight line, which the factorised model starts close
to). It is cached in the cache folder under the hash of that scene-free robot
(domains/hashing.py) and of its training configuration, so every scene of one robot, and every
goal, shares it. ``train ROBOT.toml --warm-start`` starts the scene's training from its
weights instead of fresh ones (``train_field``'s ``initial``); the rest of training is
unchanged. Whether this buys iterations is measured by experiments/mbm/warm_start.py.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, replace
from pathlib import Path

from cspace_geodesic.core.cache import default_cache_dir
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.field.config import TrainConfig, run_defining
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.robot.arm import Robot
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG, RobotDataConfig, train_robot

PRIOR_TRAIN = ROBOT_TRAIN_CONFIG.replace(all_pairs=True, select_every=0, convergence="paper",
                                         max_iterations=4000)
"""The prior's training: the robot default's loss weights and network, all pairs, the paper's
stopping rule, at most 4000 iterations."""
PRIOR_DATA = RobotDataConfig(data=PathDataConfig(paths=0, planner="RRTstar"))
"""The prior's banks (the default sizes) and no OMPL data."""


def scene_free(domain: CSpaceDomain) -> CSpaceDomain:
    """``domain``'s robot with the same joints, limits and held joints but no obstacles."""
    config = replace(domain.robot.config, obstacles=())
    return CSpaceDomain(Robot(config), tolerance=domain.tolerance, resolution=domain.resolution,
                        march_step=domain.march_step)


def prior_folder(domain: CSpaceDomain, train: TrainConfig = PRIOR_TRAIN,
                 cache_dir: str | Path | None = None) -> Path:
    """Where the prior of ``domain``'s robot lies: CACHE/prior-<robot without scene>-<config>."""
    settings = json.dumps({"train": run_defining(asdict(train)), "data": asdict(PRIOR_DATA)},
                          sort_keys=True, default=str)
    key = hashlib.sha256(settings.encode()).hexdigest()[:12]
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return cache / f"prior-{domain_hash(scene_free(domain))}-{key}"


def robot_prior(domain: CSpaceDomain, cache_dir: str | Path | None = None,
                progress: bool = True, train: TrainConfig = PRIOR_TRAIN) -> Field:
    """The prior field of ``domain``'s robot: loaded from ``prior_folder``, else trained there
    now (once per robot and configuration; 32 s for the MotionBenchMaker Panda here)."""
    folder = prior_folder(domain, train, cache_dir)
    if not (folder / "model.pt").is_file():
        free = scene_free(domain)
        if progress:
            print(f"warm start: training the prior of {domain.name}'s robot without its scene "
                  f"(once; cached in {folder})", flush=True)
        run = train_robot(free, PRIOR_DATA, train, cache_dir=cache_dir, progress=progress)
        run.save(folder, PRIOR_DATA)  # staged, then moved in: never half-written
    return Field.load(folder)


def prior_weights(domain: CSpaceDomain, train: TrainConfig,
                  cache_dir: str | Path | None = None, progress: bool = True) -> GeodesicModel:
    """The weights a warm start of ``train`` on ``domain`` begins from: ``robot_prior``'s
    model, checked to be the network ``train`` builds (``check_initial``)."""
    prior = robot_prior(domain, cache_dir, progress)
    check_initial(prior, train)
    return prior.model


def check_initial(prior: Field, train: TrainConfig) -> None:
    """InputError unless ``prior``'s network is the one ``train`` builds (width, layers,
    method), so its weights can start that training."""
    have, want = prior.model, train.new_model(prior.domain.bounds)
    a, b = have.state_dict(), want.state_dict()
    if type(have) is not type(want) or a.keys() != b.keys() or any(
            a[k].shape != b[k].shape for k in a):
        raise InputError(f"the prior's network ({type(have).__name__}, width "
                         f"{prior.config.width}, {prior.config.layers} layers) is not the one "
                         f"this training builds ({type(want).__name__}, width {train.width}, "
                         f"{train.layers} layers): a warm start needs the same network")
