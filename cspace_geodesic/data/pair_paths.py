"""All-pairs data tuples: OMPL shortest paths between random free pairs, each its own goal.

As ``ompl_data`` but for the all-pairs mode: every path runs between a start and a goal both
drawn uniformly from the free space (the config's seed), and its points are labelled relative
to that path's own goal (``label_path``: d = arc length left, ∇d = unit tangent away from the
goal); ``Dataset.goals`` [N, dof] records each tuple's goal. ``spread_starts`` does not apply.
Cached (with the same lock and damage checks) under a key distinct from the goal-conditioned
data's.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import load_or_build
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.goal_paths import (
    DATA_FORMAT,
    ROADMAP,
    PathData,
    PathDataConfig,
    _from_paths,
    _load,
    _save,
    label_path,
    plan_exact_paths,
)
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.samples.bank import default_cache_dir


def pair_cache_file(domain: CSpaceDomain, config: PathDataConfig,
                    cache_dir: str | Path | None = None) -> Path:
    """The cache file of ``config``'s pair paths on ``domain``."""
    key = hashlib.sha256(json.dumps({"format": DATA_FORMAT, "kind": "all_pairs",
                                     "domain": domain_hash(domain), "config": asdict(config)},
                                    sort_keys=True).encode()).hexdigest()[:20]
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return cache / f"{domain.name}-pairs-{key}.npz"


def ompl_pair_data(domain: CSpaceDomain, config: PathDataConfig, workers: int = 1,
                   ray_address: str | None = None, cache_dir: str | Path | None = None,
                   use_cache: bool = True) -> PathData:
    """``config.paths`` OMPL shortest paths between random free pairs and their data tuples
    (with per-tuple goals)."""
    if not use_cache:
        return _with_goals(_generate(domain, config, workers, ray_address, None), config)
    file = pair_cache_file(domain, config, cache_dir)

    def build() -> PathData:
        data = _generate(domain, config, workers, ray_address, file)
        _save(file, data, domain.dim)
        return data

    return _with_goals(load_or_build(file, lambda: _load(file, config.spacing, domain.dim),
                                     build), config)


def _generate(domain: CSpaceDomain, config: PathDataConfig, workers: int,
              ray_address: str | None, file: Path | None) -> PathData:
    """Plan the pair paths (in parallel), in a stable order."""
    if config.planner == ROADMAP:
        raise InputError("all-pairs data are OMPL paths between random pairs; the roadmap "
                         "data paths are rooted at one goal: give an OMPL planner "
                         "(--path-planner RRTstar)")
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 5]))

    def endpoints(need: int) -> np.ndarray:
        return domain.sample_interior(2 * need, rng).reshape(need, 2, domain.dim)

    def no_path(failures: int, found: int) -> str:
        return (f"{domain.name}: OMPL {config.planner} found no exact path within "
                f"{config.budget} s for {failures} random free pairs (found {found} of "
                f"{config.paths}); raise the budget")

    paths, failures, seconds = plan_exact_paths(domain, config, endpoints, workers, ray_address,
                                                no_path)
    return _from_paths(paths, config.spacing, domain.dim, failures, seconds, file)


def _with_goals(data: PathData, config: PathDataConfig) -> PathData:
    """``data`` with each tuple's goal (the last waypoint of its path) in ``Dataset.goals``."""
    ds = data.dataset
    counts = [len(label_path(p, config.spacing)) for p in data.paths]
    ends = np.array([p[-1] for p in data.paths]).reshape(len(data.paths), ds.points.shape[1])
    goals = np.repeat(ends, counts, axis=0)
    return replace(data, dataset=Dataset(ds.points, ds.distance, ds.gradient, goals))
