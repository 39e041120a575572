import importlib.util
import json
import subprocess
import sys
from pathlib import Path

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

ROOT = Path(__file__).resolve().parents[2]


def smoke(domain="non_convex", size=10, seed=0) -> Trial:
    return Trial(domain, size, 0.0, seed, max_iterations=5, min_iterations=5)


def test_goal_is_drawn_from_the_upper_left_region_of_the_domain():
    for name in ("convex", "non_convex", "non_simply_connected"):
        goals = np.array([sample_goal(name, s) for s in range(30)])
        assert np.all(goals >= GOAL_REGION[0]) and np.all(goals <= GOAL_REGION[1])
        assert cg.load_domain(name).contains(goals).all()
        np.testing.assert_array_equal(goals[3], sample_goal(name, 3))
    assert len({tuple(sample_goal("non_convex", s)) for s in range(12)}) == 12


def test_smoke_sweep_script_writes_results_and_resumes(tmp_path):
    cmd = [sys.executable, str(ROOT / "experiments" / "ablation_quantity.py"), "--smoke",
           "--workers", "2", "--out", str(tmp_path), "--quiet"]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    trials = sorted((tmp_path / "trials").glob("*.json"))
    assert len(trials) == 2
    records = [json.loads(p.read_text()) for p in trials]
    assert all(r["status"] == "ok" and r["train"]["iterations"] == 20 for r in records)
    for name in ("quantity_faithful.md", "quantity_faithful.json", "quantity_faithful.png"):
        assert (tmp_path / name).is_file()
    # the table is the trials' statistics, recomputed here from the trial records: population
    # mean, std, min, max per metric in the cell of their domain and data size, and the
    # markdown prints them (fails if a trial is dropped, a cell mixed up or a number misprinted)
    table = json.loads((tmp_path / "quantity_faithful.json").read_text())["cells"]
    cell = table[f"{records[0]['trial']['domain']}/{records[0]['trial']['data_size']}"]
    md = (tmp_path / "quantity_faithful.md").read_text()
    for metric in ("e_distance", "e_gradient", "e_boundary"):
        values = np.array([r["metrics"][metric] for r in records])
        assert cell[metric]["n"] == 2
        np.testing.assert_allclose([cell[metric][k] for k in ("mean", "std", "min", "max")],
                                   [values.mean(), values.std(), values.min(), values.max()])
        assert f"**ours** {values.mean():.3g} ± {values.std():.3g}" in md
    assert sum(c["e_distance"]["n"] for c in table.values()) == 2  # no other cell has trials
    stamps = [p.stat().st_mtime_ns for p in trials]
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert [p.stat().st_mtime_ns for p in trials] == stamps  # finished trials were skipped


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
