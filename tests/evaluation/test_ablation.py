import importlib.util
import json

import numpy as np
import pytest

import cspace_geodesic as cg
from cspace_geodesic.evaluation.ablation import (
    GOAL_REGION,
    Trial,
    run_sweep,
    sample_goal,
    trial_path,
)


def smoke(domain="non_convex", size=10, seed=0) -> Trial:
    return Trial(domain, size, 0.0, seed, max_iterations=5, min_iterations=5)


def test_goal_is_drawn_from_the_upper_left_region_of_the_domain():
    for name in ("convex", "non_convex", "non_simply_connected"):
        goals = np.array([sample_goal(name, s) for s in range(30)])
        assert np.all(goals >= GOAL_REGION[0]) and np.all(goals <= GOAL_REGION[1])
        assert cg.load_domain(name).contains(goals).all()
        np.testing.assert_array_equal(goals[3], sample_goal(name, 3))
    assert len({tuple(sample_goal("non_convex", s)) for s in range(12)}) == 12


def test_a_crashing_trial_is_recorded_and_does_not_stop_the_sweep(tmp_path):
    bad, good = smoke(domain="no_such_domain"), smoke()
    records = run_sweep([bad, good], tmp_path, workers=1, progress=False)
    assert [r["status"] for r in records] == ["failed", "ok"]
    assert "no_such_domain" in records[0]["error"]
    saved = json.loads(trial_path(tmp_path, bad).read_text())
    assert saved["status"] == "failed" and "Traceback" in saved["error"]
    again = run_sweep([bad, good], tmp_path, workers=1, progress=False)
    assert again[1] == records[1]  # the finished one is read back, not rerun
    assert again[0]["status"] == "failed"  # the failed one was tried again


def test_pool_and_serial_give_the_same_numbers(tmp_path):
    trials = [smoke(seed=0), smoke(seed=1)]
    serial = run_sweep(trials, tmp_path / "a", workers=1, progress=False)
    pooled = run_sweep(trials, tmp_path / "b", workers=2, progress=False)
    for a, b in zip(serial, pooled, strict=True):
        assert a["goal"] == b["goal"]
        assert a["metrics"]["e_distance"] == pytest.approx(b["metrics"]["e_distance"], rel=1e-4)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray is not installed "
                    "(pip install '.[cluster]')")
def test_sweep_through_a_local_ray_with_two_cpus(tmp_path):
    trials = [smoke(seed=0), smoke(seed=1)]
    records = run_sweep(trials, tmp_path, workers=2, ray_address="local", progress=False)
    assert [r["status"] for r in records] == ["ok", "ok"]
    assert len(list((tmp_path / "trials").glob("*.json"))) == 2
