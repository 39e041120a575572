"""The foundation's headline numbers: seed 0, goal (-0.5, 0.5), trained to convergence.

Run: .venv/bin/python experiments/paper/foundation_metrics.py   (about 2 minutes on 2 cores)
Writes experiments/results/foundation_metrics.json.
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path

import numpy as np
import torch

import cspace_geodesic as cg
from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import capture, stamped

CASES = [("convex", 0), ("non_convex", 0), ("non_convex", 10)]


def main() -> None:
    rows = []
    for name, size in CASES:
        run = cg.train_polygon(cg.load_domain(name), np.array([-0.5, 0.5]), size, 0.0,
                               cg.TrainConfig(seed=0), progress=True)
        row = {"domain": name, "data": size, "iterations": run.result.iterations,
               "converged": run.result.converged,
               "iterations_per_second": run.result.iterations_per_second,
               **run.metrics.to_json()}
        rows.append(row)
        print(f"{name:>22} data={size:<3} it={row['iterations']:<5} "
              f"{row['iterations_per_second']:.1f} it/s  e_distance={row['e_distance']:.4f} "
              f"e_gradient={row['e_gradient']:.4f} e_boundary={row['e_boundary']:.4f}")
    out = Path(__file__).parents[1] / "results" / "foundation_metrics.json"
    write_json(out, stamped({"seed": 0, "goal": [-0.5, 0.5], "rows": rows,
                             "machine": {"cpu": platform.processor() or platform.machine(),
                                         "threads": torch.get_num_threads(),
                                         "torch": torch.__version__}},
                            {"seed": 0, "goal": [-0.5, 0.5]}))


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.split("\n")[0]).parse_args()  # --help only
    capture()
    main()
