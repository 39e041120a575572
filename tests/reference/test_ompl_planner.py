import numpy as np
import pytest
from robot_fixtures import robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner, path_length
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference


@pytest.fixture(scope="module")
def planar():
    domain = robot_domain("planar2")
    return domain, OmplPlanner(domain), robot_fmm_reference(domain, cells_per_axis=128)


@pytest.mark.parametrize("planner", ["RRTConnect", "RRTstar"])
def test_path_is_valid_and_not_shorter_than_fmm(planar, planner):
    domain, ompl, fmm = planar
    start = np.array([0.0, 0.0])  # straight_right: the geodesic to reach_left bends round obstacles
    # RRTConnect stops at its first solution; RRT* runs its budget (ample even on a busy machine)
    r = ompl.plan(start, domain.robot.goal, OmplConfig(planner=planner, budget=2.0, simplify=0.2))
    assert r.exact and not r.approximate and r.planner == planner
    np.testing.assert_allclose(r.path[0], start)
    np.testing.assert_allclose(r.path[-1], domain.robot.goal)
    assert domain.segment_valid(r.path[:-1], r.path[1:]).all()
    assert r.length == pytest.approx(path_length(r.path))
    cell = np.max(np.ptp(domain.bounds, axis=0)) / 127
    d_fmm = float(fmm(start[None])[0])
    assert r.length >= d_fmm - 2 * cell, (r.length, d_fmm)
    # and a sensible path: RRTConnect is not optimal and takes either way round the obstacles,
    # simplified; measured over seeds 0-39: 0.98-1.07 x FMM one way, 1.36-1.42 x the other.
    # RRT* (asymptotically optimal, 2 s): 0.98-1.04 x over seeds 0-5. Below 1 is FMM's grid.
    assert r.length < {"RRTConnect": 1.5, "RRTstar": 1.2}[planner] * d_fmm, (r.length, d_fmm)
    assert set(r.to_json()) >= {"exact", "approximate", "path", "length", "seconds", "status"}


def test_interpolation_respects_resolution(planar):
    domain, ompl, _ = planar
    r = ompl.plan([0.0, 0.0], domain.robot.goal, OmplConfig(planner="RRTConnect", budget=30.0,
                                                            simplify=0.1, interpolate=True))
    steps = np.linalg.norm(np.diff(r.path, axis=0), axis=1)
    assert r.exact and steps.max() <= domain.resolution * 1.01


def test_no_solution_within_budget_is_not_exact(planar):
    domain, ompl, _ = planar
    r = ompl.plan([0.0, 0.0], domain.robot.goal, OmplConfig(planner="RRTstar", budget=1e-6))
    assert not r.exact and r.length == float("inf")


@pytest.mark.parametrize("start, message", [
    ([0.8, 0.2], "collides with obstacle .box."),
    ([3.5, 0.0], "outside its limits"),
    ([0.0, 0.0, 0.0], "expected 2 joint values"),
])
def test_bad_endpoints(planar, start, message):
    domain, ompl, _ = planar
    with pytest.raises(InputError, match=message):
        ompl.plan(start, domain.robot.goal, OmplConfig(budget=0.1))


def test_bad_config():
    with pytest.raises(InputError, match="expected one of"):
        OmplConfig(planner="AITstar")
    with pytest.raises(InputError, match="budget"):
        OmplConfig(budget=0)
