"""Many starts at once give the sequential planner's plans."""

import numpy as np
import pytest
from robot_fixtures import planar2_run

import cspace_geodesic as cg
from cspace_geodesic.domains.certification import first_invalid_segments
from cspace_geodesic.planning.batch import plan_batch
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig


@pytest.fixture(scope="module")
def run():
    return planar2_run()


def same_plans(seq, bat):
    assert len(seq) == len(bat)
    for a, b in zip(seq, bat, strict=True):
        assert (a.success, a.failure, a.steps) == (b.success, b.failure, b.steps)
        assert a.path.shape == b.path.shape
        np.testing.assert_allclose(b.path, a.path, rtol=0, atol=1e-9)
        assert b.length == pytest.approx(a.length, abs=1e-9)
        assert not b.repaired


@pytest.mark.parametrize("config", [DescentConfig(), DescentConfig(max_steps=40),
                                    DescentConfig(stall_steps=2, step=0.2)])
def test_batch_equals_sequential(run, config):
    field = run.field
    starts = field.domain.sample_interior(16, np.random.default_rng(7))
    starts = np.concatenate([starts, field.goal[None] + [[0.03, 0.0]], field.goal[None]])
    planner = NeuralPlanner(field, config)
    seq = [planner.plan(s) for s in starts]
    bat = planner.plan_batch(starts)
    same_plans(seq, bat)
    assert len({r.failure for r in seq}) > 1 or config == DescentConfig(max_steps=40)
    assert len({r.seconds for r in bat}) == 1  # the batch's time, shared
    assert bat[-1].success and bat[-1].steps == 0 and len(bat[-1].path) == 1


def test_one_start_and_bad_starts(run):
    field = run.field
    start = field.domain.sample_interior(1, np.random.default_rng(8))
    same_plans([NeuralPlanner(field).plan(start[0])], plan_batch(field, start))
    with pytest.raises(cg.InputError, match=r"start 1 .* is not free"):
        plan_batch(field, np.array([start[0], [0.8, 0.2]]))
    with pytest.raises(cg.InputError, match=r"expected shape \[B, 2\]"):
        plan_batch(field, start[0])


@pytest.mark.parametrize("wave", [1, 3, 1000])
def test_first_invalid_segment_is_segment_valids(domains, wave):
    dom = domains["non_convex"]
    rng = np.random.default_rng(9)
    paths = [np.cumsum(rng.normal(scale=0.15, size=(k, 2)), axis=0) * 0.5 for k in
             (1, 2, 5, 30, 60, 61)]
    first = first_invalid_segments(dom, paths, wave, subdivision=1)
    for path, got in zip(paths, first, strict=True):
        ok = dom.segment_valid(path[:-1], path[1:]) if len(path) > 1 else np.ones(0, bool)
        bad = np.flatnonzero(~ok)
        assert got == (int(bad[0]) if len(bad) else None)
    assert any(f is not None for f in first) and any(f is None for f in first)
