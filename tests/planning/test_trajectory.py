"""Time-parameterised trajectories (planning/trajectory.py; issue 41's first part): the samples
keep within the limits (finite differences, +1 %), every sample joined to the next passes the
proof, the trajectory is never slower than stopping at every corner, the spline is used where
it passes, bad limits are refused. Data: RRTConnect's first solutions, not simplified
(count-stopped). Measured 2026-12-24: the spline is used on 2 of these 5 planar2 paths (a third
passed the proof but was slower than stopping) and 3 of 5 UR5 paths; on none of the 5 Panda
paths, whose splines were 16-22 % faster but failed the proof."""

import numpy as np
import pytest
from robot_fixtures import robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.planning.trajectory import (
    LIMIT_SLACK,
    SPLINE,
    TrajectoryLimits,
    _spline,
    _toppra,
    limit_excess,
    stop_at_corners,
    time_parameterise,
)
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner


def limits_of(robot, acceleration: float = 5.0) -> TrajectoryLimits:
    names = robot.config.joints
    vel = [robot.model.urdf.joint_map[j].limit.velocity or 1.0 for j in names]
    return TrajectoryLimits(tuple(names), tuple(vel), tuple([acceleration] * len(names)))


@pytest.mark.parametrize("name", ["planar2", "ur5", "panda"])
def test_trajectories_keep_their_limits_and_their_certificate(name):
    domain = robot_domain(name)
    robot = domain.robot
    limits = limits_of(robot)
    methods = []
    for k in range(5):
        start = domain.sample_interior(1, np.random.default_rng(k))[0]
        path = OmplPlanner(domain).plan(start, robot.goal, OmplConfig(
            planner="RRTConnect", budget=30.0, simplify=0.0, seed=k)).path
        traj = time_parameterise(domain, path, limits, rate=100.0)
        methods.append(traj.method)
        dt = np.diff(traj.time_from_start)
        assert np.all(dt > 0) and np.all(dt <= 0.01 + 1e-12)
        v = np.diff(traj.positions, axis=0) / dt[:, None]
        a = np.diff(traj.velocities, axis=0) / dt[:, None]
        assert np.all(np.abs(v) <= 1.01 * np.asarray(limits.velocity)), np.abs(v).max(0)
        assert np.all(np.abs(a) <= 1.01 * np.asarray(limits.acceleration)), np.abs(a).max(0)
        np.testing.assert_allclose(traj.positions[0], path[0], atol=1e-9)
        np.testing.assert_allclose(traj.positions[-1], path[-1], atol=1e-9)
        assert first_invalid_segment(domain, traj.positions, 4, prove=True) is None
        assert traj.duration <= stop_at_corners(path, limits, 100.0)[0][-1] + 1e-9
    if name != "panda":
        assert SPLINE in methods, methods


def test_a_spline_that_overshoots_between_gridpoints_is_made_again():
    """TOPP-RA keeps the limits at its gridpoints; on these random 2-joint paths its raw
    profile overshoots them between samples (by up to ~2 %). The spline the planner uses keeps
    them (``limit_excess`` within the slack) and costs at most a few per cent of duration."""
    limits = TrajectoryLimits(("a", "b"), (1.0, 1.0), (2.0, 2.0))
    rng = np.random.default_rng(0)
    raw_excess = []
    for _ in range(8):
        path = np.cumsum(rng.normal(scale=0.3, size=(8, 2)), axis=0)
        raw = _toppra(path, np.array(limits.velocity), np.array(limits.acceleration), 100.0)
        kept = _spline(path, limits, 100.0)
        raw_excess.append(limit_excess(*raw, limits))
        assert kept is not None
        assert limit_excess(*kept, limits) <= 1.0 + LIMIT_SLACK
        assert kept[0][-1] <= 1.05 * raw[0][-1]
    assert max(raw_excess) > 1.0 + LIMIT_SLACK, raw_excess  # the case this guards against


def test_bad_limits_name_the_joint():
    with pytest.raises(InputError, match="'j2'"):
        TrajectoryLimits(("j1", "j2"), (1.0, 0.0), (1.0, 1.0))
    with pytest.raises(InputError, match="acceleration"):
        TrajectoryLimits(("j1", "j2"), (1.0, 1.0), (1.0,))
