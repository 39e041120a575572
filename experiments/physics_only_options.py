"""What the training options do for physics-only learning on the non-convex domain.

Run: .venv/bin/python experiments/physics_only_options.py [--seeds 0 1 2 3]
Seeds as in the ablation (the seed draws the goal); writes
experiments/results/physics_only_options.json and prints e_distance / e_boundary per seed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import capture, stamped
from cspace_geodesic.domains.loading import load_domain
from cspace_geodesic.evaluation.ablation import sample_goal
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.training.polygon import train_polygon

OPTIONS = {
    "faithful": {},
    "soner_weight_10": {"weight_soner": 10.0},
    "euclidean_curriculum_1000": {"curriculum_iterations": 1000,
                                  "curriculum_metric": "euclidean"},
    "graph_curriculum_1000": {"curriculum_iterations": 1000, "curriculum_metric": "graph"},
    "residual_resampling_0.5": {"adaptive_fraction": 0.5},
    "residual_resampling_0.5_soner_10": {"adaptive_fraction": 0.5, "weight_soner": 10.0},
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    p.add_argument("--options", nargs="+", choices=list(OPTIONS), default=list(OPTIONS))
    args = p.parse_args()
    capture()
    torch.set_num_threads(1)
    domain = load_domain("non_convex")
    rows = []
    for name in args.options:
        for seed in args.seeds:
            run = train_polygon(domain, sample_goal("non_convex", seed), 0, 0.0,
                                TrainConfig(seed=seed, **OPTIONS[name]), progress=False)
            rows.append({"option": name, "seed": seed, "iterations": run.result.iterations,
                         **run.metrics.to_json()})
            print(f"{name:>34} seed {seed}: e_distance {run.metrics.e_distance:.3f} "
                  f"e_boundary {run.metrics.e_boundary:.3f} ({run.result.iterations} it)",
                  flush=True)
    write_json(Path(__file__).parent / "results" / "physics_only_options.json",
               stamped({"domain": "non_convex", "data": 0, "options": OPTIONS, "rows": rows},
                       {"args": vars(args), "options": OPTIONS}))


if __name__ == "__main__":
    main()
