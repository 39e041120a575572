"""An OMPL path counts as exact only when it joins the start to the goal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mbm_problems import MBM_PROBLEMS

from cspace_geodesic.cli.app import main
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner

REPO = Path(__file__).resolve().parents[2]
PROBLEM = MBM_PROBLEMS / "table_pick_panda"


def test_aorrtc_zero_length_path_is_not_exact(tmp_path):
    """AORRTC answers this query (seed 0) with a two-state path at the goal, length 0, which
    OMPL calls exact; it is a failure, not a solution."""
    toml = tmp_path / "table_pick.toml"
    assert main(["import-moveit", str(PROBLEM / "scene0001.yaml"), "--request",
                 str(PROBLEM / "request0001.yaml"), "--robot",
                 str(REPO / "robots" / "panda_mbm.toml"), "--out", str(toml)]) == 0
    domain = CSpaceDomain.from_toml(toml)
    start = np.array(domain.robot.config.named("start"))
    goal = domain.robot.goal
    r = OmplPlanner(domain).plan(start, goal, OmplConfig(planner="AORRTC", budget=2.0,
                                                         simplify=0.2, seed=0))
    if r.exact:  # a real solution: it joins the two and is at least the straight line long
        np.testing.assert_allclose(r.path[0], start)
        np.testing.assert_allclose(r.path[-1], goal)
        assert r.length >= np.linalg.norm(goal - start) - 1e-9
    else:
        assert r.length == float("inf")
