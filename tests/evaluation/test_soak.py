"""The soak runner's re-check (studies/soak.py) refuses what collides at the finer
resolution and passes what is free; the committed study files are its configurations."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
from robot_fixtures import ROBOTS_DIR

from cspace_geodesic.core.dataclass_json import dataclass_from_json
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.results import PlanResult
from cspace_geodesic.studies import soak

REPO = Path(__file__).resolve().parents[2]


def plan(path: np.ndarray) -> PlanResult:
    return PlanResult(True, path, float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
                      0.0, None, 0)


def test_the_recheck_refuses_a_collision_and_passes_a_free_path():
    fine = CSpaceDomain.from_toml(ROBOTS_DIR / "planar2.toml", resolution=0.001)
    rng = np.random.default_rng(0)
    free = fine.sample_interior(400, rng)
    goal = fine.robot.goal
    # a free straight segment and one that crosses an obstacle, both from free configurations
    ok = next(q for q in free if fine.segment_valid(q[None], goal[None])[0])
    bad = next(q for q in free if not fine.segment_valid(q[None], goal[None])[0])
    assert soak.recheck(fine, plan(np.stack([ok, goal])), ok, goal, 4) is None
    why = soak.recheck(fine, plan(np.stack([bad, goal])), bad, goal, 4)
    assert why is not None and why.startswith("segment 0") and "collides at 4x" in why
    assert soak.recheck(fine, plan(np.stack([ok, ok])), ok, goal, 4) == \
        "path does not join start and goal"


def test_the_study_files_are_soak_configurations():
    runs = {}
    for f in sorted((REPO / "experiments" / "trust").glob("soak*.toml")):
        doc = tomllib.loads(f.read_text())
        assert doc["runner"] == "soak" and (REPO / doc["out"]).is_dir(), f
        runs[doc["out"]] = dataclass_from_json(soak.Config, doc["config"], str(f))
    assert runs["experiments/results/soak"].queries == 1000
    assert runs["experiments/results/soak/raw"].hybrid_every == 0
    assert runs["experiments/results/soak_two_level"].queries == 2000
