"""The README's picture: the non-convex domain, 10 exact data points, seed 0, goal (-0.5, 0.5).

The same training as ``cspace-geodesic train non_convex --goal -0.5,0.5 --data 10 --seed 0``
(default TrainConfig, to convergence) and the same figure as its ``field.png``.

Run (about a minute on one thread):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/paper/demo_field.py
Writes experiments/results/demo_field.png and demo_field.json (metrics, provenance).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from cspace_geodesic.viz.field_figure import save_field_figure

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import capture, stamped
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.training.polygon import train_polygon

RESULTS = Path(__file__).parents[1] / "results"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    capture()
    domain, goal, config = load_domain("non_convex"), np.array([-0.5, 0.5]), TrainConfig(
        seed=args.seed)
    run = train_polygon(domain, goal, 10, 0.0, config, progress=False)
    title = (f"{domain.name}, data=10, η=0.0, seed={args.seed}: "
             f"e_distance={run.metrics.e_distance:.3f}")
    save_field_figure(RESULTS / "demo_field.png", run.field, run.dataset, run.reference, title)
    write_json(RESULTS / "demo_field.json", stamped(
        {"metrics": run.metrics.to_json(), "train": run.result.to_json()},
        {"domain": "non_convex", "goal": goal, "data": 10, "noise": 0.0, "train": config}))
    print(f"e_distance {run.metrics.e_distance:.4f} after {run.result.iterations} iterations")


if __name__ == "__main__":
    main()
