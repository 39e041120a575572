from pathlib import Path

import numpy as np
from robot_fixtures import ROBOTS_DIR, robot_domain

from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference


def test_fmm_equals_euclidean_without_obstacles(tmp_path: Path):
    (tmp_path / "free.toml").write_text(
        f'name = "free2"\nurdf = "{ROBOTS_DIR / "planar2.urdf"}"\n'
        f'joints = ["joint1", "joint2"]\ngoal = [0.5, -0.3]\n')
    dom = CSpaceDomain.from_toml(tmp_path / "free.toml")
    grid = robot_fmm_reference(dom, cells_per_axis=128)
    x = np.random.default_rng(9).uniform(dom.bounds[0], dom.bounds[1], size=(500, 2))
    err = np.abs(grid(x) - np.linalg.norm(x - dom.robot.goal, axis=1))
    assert not np.isnan(err).any()
    assert err.max() < 0.03 and err.mean() < 0.01  # measured: 0.011 max, 0.004 mean


def test_fmm_with_obstacles_is_at_least_euclidean():
    dom = robot_domain("planar2")
    grid = robot_fmm_reference(dom, cells_per_axis=128)
    x = dom.sample_interior(300, np.random.default_rng(10))
    d = grid(x)
    eucl = np.linalg.norm(x - dom.robot.goal, axis=1)
    ok = np.isfinite(d)
    assert ok.mean() > 0.9
    assert np.all(d[ok] >= eucl[ok] - 0.03)
    assert np.any(d[ok] > eucl[ok] + 0.2)  # the obstacles force detours
    assert np.isnan(grid.distance).any()  # colliding cells are masked
