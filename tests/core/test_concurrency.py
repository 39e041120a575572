"""Two processes building the same sample bank, OMPL data and sweep trials at once never corrupt
each other's files; the lock makes one build and the other load the same content."""

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
from robot_fixtures import robot_domain

from cspace_geodesic.core.atomic_io import file_lock, lock_path
from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data
from cspace_geodesic.evaluation.ablation import load_record, write_record
from cspace_geodesic.samples.bank import load_or_create_bank

HERE = Path(__file__).resolve().parent


def leftovers(folder: Path) -> list[Path]:
    """Temporary or lock files anywhere under ``folder``."""
    return [p for p in folder.rglob(".*") if p.suffix in (".tmp", ".lock")]


def test_two_processes_build_the_same_cache_entries_and_trials(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(HERE.parent)}
    procs = [subprocess.Popen([sys.executable, str(HERE / "concurrency_worker.py"),
                               str(tmp_path), str(me)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT) for me in (0, 1)]
    for p in procs:
        output = p.communicate(timeout=400)[0].decode()
        assert p.returncode == 0, output[-3000:]
    a, b = (json.loads((tmp_path / f"result-{me}.json").read_text()) for me in (0, 1))
    for key in ("bank", "data"):
        # exactly one process built the entry; the other waited for it and loaded it
        assert sorted([a[key]["from_cache"], b[key]["from_cache"]]) == [False, True], key
        assert a[key]["digest"] == b[key]["digest"] and a[key]["path"] == b[key]["path"]
    with np.load(a["bank"]["path"], allow_pickle=False) as z:
        assert z["free"].shape == (2000, 2) and z["boundary"].shape == (1000, 2)
    assert [r["status"] for r in a["sweep"] + b["sweep"]] == ["ok"] * 2
    assert [r["metrics"] for r in a["sweep"]] == [r["metrics"] for r in b["sweep"]]
    for trial in (tmp_path / "sweep" / "trials").glob("*.json"):
        assert load_record(trial) is not None, trial
    assert not leftovers(tmp_path)


def test_file_lock_excludes_threads_and_is_removed(tmp_path):
    target = tmp_path / "counter"
    target.write_text("0")
    inside = []

    def bump() -> None:
        for _ in range(40):
            with file_lock(target):
                inside.append(1)
                assert len(inside) == 1  # nobody else holds it
                target.write_text(str(int(target.read_text()) + 1))
                inside.pop()

    threads = [threading.Thread(target=bump) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert target.read_text() == "120" and not lock_path(target).exists()


def test_a_failure_never_replaces_a_finished_trial(tmp_path):
    path = tmp_path / "trials" / "t.json"
    ok = {"id": "t", "status": "ok", "metrics": {"e_distance": 0.1}}
    assert write_record(path, ok) == ok
    assert write_record(path, {"id": "t", "status": "failed", "error": "boom"}) == ok
    assert load_record(path) == ok
    path.write_text("[1, 2]")  # not a record: rerun, never a crash
    assert load_record(path) is None


def test_damaged_cache_files_are_rebuilt_not_used(tmp_path, caplog):
    domain = robot_domain("planar2")
    bank = load_or_create_bank(domain, 64, 16, seed=2, cache_dir=tmp_path, progress=False)
    bank.path.write_bytes(b"PK\x03\x04 truncated")
    again = load_or_create_bank(domain, 64, 16, seed=2, cache_dir=tmp_path, progress=False)
    assert not again.from_cache and "unreadable cache file" in caplog.text
    np.testing.assert_array_equal(again.free, bank.free)
    config = PathDataConfig(paths=1, planner="RRTConnect", budget=5.0, simplify=0.0,
                            first_solution=True, seed=4)
    data = ompl_path_data(domain, None, config, cache_dir=tmp_path)
    with open(data.path, "wb") as fh:  # well-formed npz, inconsistent content
        np.savez(fh, vertices=np.zeros((3, 2)), counts=np.array([5]), failures=0, seconds=0.0)
    again = ompl_path_data(domain, None, config, cache_dir=tmp_path)
    assert not again.from_cache and "inconsistent paths" in caplog.text
    np.testing.assert_array_equal(np.concatenate(again.paths), np.concatenate(data.paths))
    assert not leftovers(tmp_path)
