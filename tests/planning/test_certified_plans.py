"""Every planner reports paths through the one certification (domains/certification.py)."""

from dataclasses import replace

import numpy as np
import pytest
from robot_fixtures import planar2_run

from cspace_geodesic.domains.certification import first_invalid_segment
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.planning.batch import descend_batch
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig, Failure
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner


class Unprovable(CSpaceDomain):
    """A robot C-space whose proof refuses every segment."""

    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.zeros(len(a), dtype=bool)


class Counting(CSpaceDomain):
    """A robot C-space that counts the segments ``segment_valid`` is asked about."""

    asked = 0

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        self.asked += len(a)
        return super().segment_valid(a, b)


@pytest.fixture(scope="module")
def run():
    return planar2_run()


def first_refused_one_by_one(domain: CSpaceDomain, path: np.ndarray) -> int | None:
    """The first segment of ``path`` [K, dof] whose ends are not both free or which the
    Domain's proof refuses, asked segment by segment of the Domain itself: what the
    certification must answer on a robot (its proof suffices), without certification.py's
    batching, chained ends or early exits."""
    for i in range(len(path) - 1):
        a, b = path[i:i + 1], path[i + 1:i + 2]
        if not (domain.contains(a)[0] and domain.contains(b)[0]
                and domain.prove_segments(a, b)[0]):
            return i
    return None


def test_plans_are_cut_at_the_first_segment_the_certification_refuses(run):
    """The planner cuts each descent at the first segment the Domain refuses, found segment
    by segment without certification.py (``first_refused_one_by_one``), and, checked by a
    plain resolution check 16x finer than the certification's (no proof): every kept segment
    is free, and a descent the fine check finds a collision in is cut at or before that
    segment (the proof may refuse earlier, never later). Fails if the cut is made after the
    first refused segment, before it, or not made at all. Shown to fail (2026-12-23) with
    certification's ``_after_first`` broken to refuse, in a path with a refused end, the
    segment before the first refused one too (``arange(n) >= first - 1``): cut at 9 where
    11 was expected, while the earlier form of this test, whose expected cut came from
    ``first_invalid_segment`` itself, passed under the same break."""
    field, domain = run.field, run.field.domain
    config = DescentConfig(step=0.4, min_step=0.2)  # long steps: some land in the obstacles
    assert config.certify_proof and domain.proof_suffices  # what the oracle assumes
    starts = domain.sample_interior(24, np.random.default_rng(5))
    uncut, _ = descend_batch(field, starts, field.goal, config)
    expected = [first_refused_one_by_one(domain, p) for p in uncut]
    assert any(e is None for e in expected) and any(e is not None for e in expected)
    assert expected == [first_invalid_segment(domain, p, config.certify_subdivision,
                                              config.certify_proof) for p in uncut]
    fine = CSpaceDomain(domain.robot, resolution=domain.resolution / config.certify_subdivision
                        / 16)
    hits = [np.flatnonzero(~fine.segment_valid(p[:-1], p[1:])) for p in uncut]
    assert sum(len(h) > 0 for h in hits) >= 3  # the fine check sees collisions too
    for bad, hit in zip(expected, hits, strict=True):
        if len(hit):
            assert bad is not None and bad <= hit[0]
    planner = NeuralPlanner(field, config)
    sequential = [planner.plan(s) for s in starts]
    batched = planner.plan_batch(starts)
    for path, bad, one, many in zip(uncut, expected, sequential, batched, strict=True):
        for r in (one, many):
            if bad is None:
                assert r.failure != Failure.COLLISION and len(r.path) == len(path)
            else:
                assert r.failure == Failure.COLLISION and len(r.path) == bad + 1
            assert first_invalid_segment(domain, r.path, config.certify_subdivision,
                                         config.certify_proof) is None
            assert fine.segment_valid(r.path[:-1], r.path[1:]).all()


def test_descent_and_repair_ask_the_domain_for_its_proof(run):
    field = replace(run.field, domain=Unprovable(run.field.domain.robot))
    start = field.goal + np.array([0.03, 0.0])  # one short straight segment, free
    planner = NeuralPlanner(field, DescentConfig(repair_attempts=1))
    raw = planner.plan(start)
    assert raw.failure == Failure.COLLISION and len(raw.path) == 1
    assert planner.plan_batch(start[None])[0].failure == Failure.COLLISION
    assert NeuralPlanner(field, DescentConfig(certify_proof=False)).plan(start).success
    hybrid = planner.plan_hybrid(start, raw=raw)  # OMPL finds a path; its proof fails too
    assert hybrid.repaired and hybrid.failure == Failure.REPAIR_FAILED


def test_ompl_motions_are_the_domain_s_segment_check(run):
    domain = Counting(run.field.domain.robot)
    r = OmplPlanner(domain).plan([0.0, 0.0], domain.robot.goal, OmplConfig(
        planner="RRTConnect", budget=5.0, simplify=0.1, prove_motions=False))
    assert r.exact and domain.asked > 0
    assert first_invalid_segment(domain, r.path, subdivision=1) is None


def test_ompl_motions_are_proven_so_exact_paths_are_certified(run):
    """The default motion validator proves each motion: every segment of an exact path is
    certified with the proof, as neural paths are; a domain whose proof refuses everything
    gets no path at all."""
    domain = Counting(run.field.domain.robot)
    for seed in range(3):
        r = OmplPlanner(domain).plan([0.0, 0.0], domain.robot.goal,
                                     OmplConfig(planner="RRTConnect", budget=5.0, seed=seed))
        assert r.exact
        assert first_invalid_segment(domain, r.path, subdivision=4, prove=True) is None
    r = OmplPlanner(Unprovable(domain.robot)).plan(
        [0.0, 0.0], domain.robot.goal, OmplConfig(planner="RRTConnect", budget=0.5))
    assert not r.exact
