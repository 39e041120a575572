"""All-pairs planar2 field against FMM for three goals, beside the goal-conditioned field.

Trains ``cspace-geodesic train robots/planar2.toml --all-pairs --paths 20 --max-iterations 2000``
(the robot defaults otherwise: 20000 / 10000 banks, RRT* 2 s per path, Soner weight 100), then
measures the max and mean |d − d_fmm| (256² FMM grid) for the robot's goal and two other named
configurations; the goal-conditioned figure is read from experiments/results/planar2/
metrics.json (the robot pipeline's run). Writes experiments/results/planar2/all_pairs.json and
.md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/robots/all_pairs_planar2.py [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json  # noqa: E402
from cspace_geodesic.core.provenance import capture, rerun_command, stamped  # noqa: E402
from cspace_geodesic.evaluation.installed_command import run_command
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics  # noqa: E402
from cspace_geodesic.training.robot import load_robot_field  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "experiments" / "results" / "planar2"
GOALS = {"reach_left (default)": [2.4, -0.6], "folded_down": [-1.5, 2.0],
         "straight_right": [0.0, 0.0]}


def run(out: Path, paths: int, iterations: int) -> dict:
    argv = ["train", str(ROOT / "robots" / "planar2.toml"), "--all-pairs", "--paths", str(paths),
            "--max-iterations", str(iterations), "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    run_command(argv)
    seconds = time.perf_counter() - t0
    field = load_robot_field(out)
    train = json.loads((out / "train.json").read_text())
    rows = []
    for name, goal in GOALS.items():
        m = fmm_metrics(field.for_goal(np.array(goal)))
        rows.append({"goal": name, "q": goal, "max_error": m.metrics.e_distance,
                     "mean_error": m.metrics.mean_abs_distance,
                     "max_relative": m.e_distance_relative,
                     "mean_relative": m.mean_distance_relative, "max_distance": m.max_distance})
    reference = json.loads((RESULTS / "metrics.json").read_text())
    return {"command": "cspace-geodesic " + " ".join(argv[:1] + ["robots/planar2.toml"]
                                                      + argv[2:-3]),
            "script": rerun_command(__file__).strip(),
            "iterations": train["train_result"]["iterations"],
            "data": train["data"], "seconds": seconds, "all_pairs": rows,
            "goal_conditioned": {"goal": "reach_left", "command": reference.get("command"),
                                 "max_error": reference["metrics"]["e_distance"],
                                 "mean_error": reference["metrics"]["mean_abs_distance"],
                                 "max_relative": reference["e_distance_relative"],
                                 "mean_relative": reference["mean_distance_relative"]}}


def markdown(result: dict) -> str:
    lines = [f"Command: `{result['command']}` ({result['iterations']} iterations, "
             f"{result['data']['paths']} pair paths, {result['data']['points']} data points, "
             f"{result['seconds']:.0f} s)", "",
             "| field | goal | max \\|Δd\\| (rad) | mean \\|Δd\\| (rad) | max / d_max | "
             "mean / d_max |", "|---|---|---|---|---|---|"]
    rows = [("all-pairs", r) for r in result["all_pairs"]]
    lines += [f"| {kind} | {r['goal']} | {r['max_error']:.3f} | {r['mean_error']:.3f} | "
              f"{100 * r['max_relative']:.1f}% | {100 * r['mean_relative']:.1f}% |"
              for kind, r in [*rows, ("goal-conditioned", result["goal_conditioned"])]]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "planar2-all-pairs")
    parser.add_argument("--paths", type=int, default=20)
    parser.add_argument("--iterations", type=int, default=2000)
    args = parser.parse_args()
    capture()
    result = run(args.out, args.paths, args.iterations)
    write_json(RESULTS / "all_pairs.json", stamped(result, vars(args)))
    text = markdown(result)
    write_atomic(RESULTS / "all_pairs.md", lambda tmp: tmp.write_text(text))
    print(text)
