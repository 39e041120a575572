"""planar2: raw planning success and FMM error against the Soner loss weight.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/robots/soner_weight_planar2.py
        [--weights 1 10 30 100]

(about 3 minutes per weight on 2 free cores). Seed 0, 10 OMPL RRT* paths (2 s, cached), banks
20000 free / 10000 boundary, 2000 iterations; the 100 queries are those of the robot pipeline's
comparison (seed 0). Writes experiments/results/planar2/soner_weight.json.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG, RobotDataConfig, train_robot

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", type=float, nargs="+", default=[1.0, 10.0, 30.0, 100.0])
    p.add_argument("--iterations", type=int, default=2000)
    args = p.parse_args()
    capture()
    torch.set_num_threads(1)
    domain = CSpaceDomain.from_toml(ROOT / "robots" / "planar2.toml")
    config = RobotDataConfig(data=PathDataConfig(paths=10, budget=2.0))
    # the starts of comparison.compare with seed 0
    starts = domain.sample_interior(100, np.random.default_rng(np.random.SeedSequence([0, 4])))
    rows = []
    for w in args.weights:
        train = ROBOT_TRAIN_CONFIG.replace(seed=0, min_iterations=args.iterations,
                                           max_iterations=args.iterations, weight_soner=w)
        run = train_robot(domain, config, train, progress=False)
        m = fmm_metrics(run.field)
        results = [NeuralPlanner(run.field).plan(s) for s in starts]
        row = {"weight_soner": w, "raw_success": float(np.mean([r.success for r in results])),
               "failures": dict(Counter(r.failure.value for r in results if r.failure)),
               "e_distance_relative": m.e_distance_relative,
               "mean_distance_relative": m.mean_distance_relative,
               "e_boundary": m.metrics.e_boundary, "train_seconds": run.seconds["train"]}
        rows.append(row)
        print(row, flush=True)
    write_json(ROOT / "experiments" / "results" / "planar2" / "soner_weight.json",
               stamped({"command": rerun_command(__file__).strip(),
                        "iterations": args.iterations, "rows": rows}, vars(args)))


if __name__ == "__main__":
    main()
