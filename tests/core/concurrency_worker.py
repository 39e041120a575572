"""One of two processes that build the same cache entries and sweep trials at the same time
(test_concurrency.py): ``python concurrency_worker.py FOLDER ME``. Writes FOLDER/result-ME.json."""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.ablation import Trial, run_sweep
from cspace_geodesic.samples.bank import load_or_create_bank

ROBOT = Path(__file__).resolve().parents[2] / "robots" / "planar2.toml"
BANK = (2000, 1000, 5)
"""free, boundary, seed: about a second of FCL sampling."""
DATA = PathDataConfig(paths=2, planner="RRTConnect", budget=30.0, simplify=0.0,
                      first_solution=True, seed=11)
TRIALS = [Trial("convex", 0, 0.0, 0, max_iterations=20, min_iterations=20)]


def barrier(folder: Path, phase: str, me: int) -> None:
    """Wait until both processes reached ``phase``."""
    (folder / f"at-{phase}-{me}").touch()
    while not all((folder / f"at-{phase}-{k}").exists() for k in (0, 1)):
        time.sleep(0.005)


def digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def main(folder: Path, me: int) -> None:
    t0 = time.perf_counter()
    domain = CSpaceDomain.from_toml(ROBOT)
    cache = folder / "cache"
    barrier(folder, "bank", me)
    t1 = time.perf_counter()
    bank = load_or_create_bank(domain, *BANK, cache_dir=cache, progress=False)
    t2 = time.perf_counter()
    barrier(folder, "data", me)
    data = ompl_path_data(domain, None, DATA, cache_dir=cache)
    t3 = time.perf_counter()
    barrier(folder, "sweep", me)
    records = run_sweep(TRIALS, folder / "sweep", progress=False)
    t4 = time.perf_counter()
    write_json(folder / f"result-{me}.json", {
        "seconds": {"start": t1 - t0, "bank": t2 - t1, "data": t3 - t2, "sweep": t4 - t3},
        "bank": {"from_cache": bank.from_cache, "path": str(bank.path),
                 "digest": digest(bank.free, bank.boundary, bank.normals, bank.on_limits)},
        "data": {"from_cache": data.from_cache, "path": str(data.path),
                 "digest": digest(*data.paths)},
        "sweep": [{"id": r["id"], "status": r["status"], "metrics": r.get("metrics")}
                  for r in records]})


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]))
