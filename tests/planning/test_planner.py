import numpy as np
import pytest
from robot_fixtures import planar2_default_run, planar2_run, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig, Failure
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference
from cspace_geodesic.training.trainer import seeded_model


@pytest.fixture(scope="module")
def run():
    return planar2_run()


@pytest.fixture(scope="module")
def fmm():
    return robot_fmm_reference(robot_domain("planar2"), cells_per_axis=128)


def test_short_training_cuts_the_error_against_fmm(run, fmm):
    f = run.field
    untrained = Field(seeded_model(f.domain.bounds, f.config), f.domain, f.goal, f.config)
    before, after = fmm_metrics(untrained, fmm), fmm_metrics(f, fmm)
    assert run.data.n_paths == 6 and run.result.iterations == 600
    assert after.metrics.mean_abs_distance < before.metrics.mean_abs_distance / 4, (before, after)
    assert after.metrics.e_distance < before.metrics.e_distance / 2
    assert 0 < after.mean_distance_relative < 0.1


def test_plans_succeed_and_every_segment_is_certified():
    """With the robot defaults (Soner weight 100), 600 iterations and 6 count-stopped data
    paths (``FIRST_SOLUTION_RUN``: RRTConnect's first solutions, not simplified), raw descent
    reaches the goal from many of these 12 starts per bank: at least 20 of the 36 must.
    Measured (2026-12-24, AMD EPYC, issue 39) 12, 12 and 12 of 12 for bank seeds 0, 1, 2 under
    each of torch's CPU capabilities AVX512, AVX2 and DEFAULT, on an idle machine and beside
    the other tests; before, with 0.3 s of OMPL simplification in the data, 12, 4, 7 on one
    machine and 16 of 36 on another with a busy core (the load shaped the data). On the
    roadmap's data (``SMALL_RUN``) it is 12 (AVX512) and 13 (DEFAULT) of 36. Every segment of
    every path, failed ones included (the planner cuts a descent before the first segment it
    cannot certify), passes the planner's own certification and a check 4x finer than it.
    Shown to fail (2026-12-24, ``Field.evaluator`` patched before the test to answer the
    Euclidean distance to the goal and its gradient): 12 of 36 reach it. Earlier (2026-12-23),
    with that and the planner's cut removed as well, a "successful" path crossed an obstacle at
    its segment 3."""
    results, wins = [], []
    for bank_seed in (0, 1, 2):
        field = planar2_default_run(bank_seed=bank_seed).field
        domain = field.domain
        planner = NeuralPlanner(field)
        starts = domain.sample_interior(12, np.random.default_rng(3))
        plans = [planner.plan(s) for s in starts]
        results += list(zip(plans, starts, strict=True))
        wins += [r for r in plans if r.success]
    assert len(wins) >= 20, [r.failure for r, _ in results]
    sub = planner.config.certify_subdivision
    fine = CSpaceDomain(domain.robot, resolution=domain.resolution / sub / 4)
    for r in wins:
        np.testing.assert_allclose(r.path[-1], field.goal)
        assert r.failure is None and not r.repaired
    for r, s in results:
        np.testing.assert_allclose(r.path[0], s)
        assert r.success == (r.failure is None)
        # a raw plan fails by its descent or its certification, never by a repair
        assert r.failure in (None, Failure.LOCAL_MINIMUM, Failure.COLLISION,
                             Failure.STEP_LIMIT), r.failure
        if not r.success:  # a failure ends away from the goal (else it would be a success)
            assert np.linalg.norm(r.path[-1] - field.goal) > planner.config.goal_tolerance
        assert first_invalid_segment(domain, r.path, sub, prove=True) is None, r.failure
        assert fine.segment_valid(r.path[:-1], r.path[1:]).all(), r.failure


def test_plan_near_the_goal_and_json(run):
    goal = run.field.goal
    r = NeuralPlanner(run.field).plan(goal + np.array([0.03, 0.0]))
    assert r.success and r.steps == 1 and r.length == pytest.approx(0.03)
    js = r.to_json()
    assert js["success"] and js["failure"] is None and not js["repaired"]


def test_failures_are_typed_and_hybrid_repair_is_reported(run):
    planner = NeuralPlanner(run.field, DescentConfig(max_steps=3, repair_budget=30.0))
    start = np.array([0.0, 0.0])
    raw = planner.plan(start)
    assert not raw.success and raw.failure in (Failure.STEP_LIMIT, Failure.COLLISION)
    hybrid = planner.plan_hybrid(start)
    assert hybrid.success and hybrid.repaired and hybrid.descent_failure == raw.failure
    assert hybrid.repair_seconds > 0 and hybrid.to_json()["repaired"]
    fine = CSpaceDomain(run.field.domain.robot, resolution=0.0025)
    assert fine.segment_valid(hybrid.path[:-1], hybrid.path[1:]).all()
    np.testing.assert_allclose(hybrid.path[-1], run.field.goal)


@pytest.mark.parametrize("start, message", [
    ([0.8, 0.2], "collides"), ([0.0, 2.8], "outside its limits"), ([0.0], "expected 2")])
def test_bad_start(run, start, message):
    with pytest.raises(InputError, match=message):
        NeuralPlanner(run.field).plan(start)


def test_other_goal_is_refused(run):
    with pytest.raises(InputError, match="trained for the goal"):
        NeuralPlanner(run.field).plan([0.0, 0.0], goal=[-1.5, 2.0])


def test_bad_planner_config():
    with pytest.raises(InputError, match="min_step"):
        DescentConfig(step=0.01, min_step=0.1)
    with pytest.raises(InputError, match="repair_attempts"):
        DescentConfig(repair_attempts=0)
    with pytest.raises(InputError, match="straight_angle"):
        DescentConfig(straight_angle=90)
    with pytest.raises(InputError, match="straight_step"):
        DescentConfig(straight_step=0)
    with pytest.raises(InputError, match="fallback_budget"):
        DescentConfig(fallback_budget=-1.0)


def test_hybrid_repairs_through_the_goal_roadmap_before_ompl(run):
    """With no time for OMPL, the roadmap alone repairs; without the roadmap nothing does."""
    starts = [np.array([0.0, 0.0]), np.array([-0.5, -1.0])]
    planner = NeuralPlanner(run.field, DescentConfig(max_steps=3, repair_budget=1e-6,
                                                     repair_attempts=1))
    domain = run.field.domain
    for start in starts:
        hybrid = planner.plan_hybrid(start)
        assert hybrid.success and hybrid.repaired and hybrid.descent_failure is not None
        assert first_invalid_segment(domain, hybrid.path, 4, prove=True) is None
        np.testing.assert_allclose(hybrid.path[-1], run.field.goal)
    assert len(planner._roadmaps) == 1  # one roadmap toward the goal, reused
    ompl_only = NeuralPlanner(run.field, DescentConfig(max_steps=3, repair_budget=1e-6,
                                                       repair_attempts=1, repair_roadmap=False,
                                                       fallback_budget=0.0))
    failed = ompl_only.plan_hybrid(starts[0])
    assert not failed.success and failed.failure == Failure.REPAIR_FAILED


def test_hybrid_falls_back_to_ompl_from_the_start(run):
    """No repair from the cut finds a path (no roadmap, no time for OMPL): the fallback plans
    from the start itself, as a plain OMPL query would, and its path is certified."""
    start = np.array([0.0, 0.0])
    planner = NeuralPlanner(run.field, DescentConfig(max_steps=3, repair_budget=1e-6,
                                                     repair_attempts=1, repair_roadmap=False,
                                                     fallback_budget=5.0))
    hybrid = planner.plan_hybrid(start)
    assert hybrid.success and hybrid.repaired and hybrid.repaired_by == "ompl-from-start"
    assert hybrid.descent_failure is not None and hybrid.to_json()["repaired_by"] == (
        "ompl-from-start")
    np.testing.assert_allclose(hybrid.path[0], start)
    np.testing.assert_allclose(hybrid.path[-1], run.field.goal)
    assert first_invalid_segment(run.field.domain, hybrid.path, 4, prove=True) is None
