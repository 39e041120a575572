"""The descent's straight-stretch steps: success, steps, length and speed against a fixed cap.

For each trained field given, random free starts (``--seed``) are planned to its goal by the
batched raw descent (``NeuralPlanner.plan_batch``, certified as always) twice: with the fixed
cap of 0.05 rad (``DescentConfig(straight_step=0.05)``, the descent before issue 16's third
pass) and with ``DescentConfig()`` (the cap doubles up to ``straight_step`` on straight
stretches). Printed side by side per field: certified raw success, mean descent steps, median
length of the successful paths, the share of starts whose outcome is the same, and certified
queries/s (the variants take turns, ``--rounds`` times; median). Writes
experiments/results/descent_stride.{json,md}.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/descent_stride.py \
        runs/panda-pipeline runs/approach/panda runs/planar2-pipeline-quick
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from bench_common import interleaved, machine, md_table, median, save_results

from cspace_geodesic.core.provenance import capture, rerun_command
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.training.robot import load_robot_field

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
VARIANTS = {"fixed cap 0.05": DescentConfig(straight_step=0.05), "straight steps": DescentConfig()}


def compare(run: Path, starts: int, seed: int, rounds: int) -> dict:
    """Both variants on ``starts`` random free starts of the field in ``run``."""
    field = load_robot_field(run)
    qs = field.domain.sample_interior(starts, np.random.default_rng(seed))
    planners = {k: NeuralPlanner(field, c) for k, c in VARIANTS.items()}
    plans = {k: p.plan_batch(qs) for k, p in planners.items()}
    times = interleaved({k: (lambda p=p: p.plan_batch(qs)) for k, p in planners.items()},
                        rounds)
    out = {"run": str(run), "starts": starts}
    for k, ps in plans.items():
        ok = [p for p in ps if p.success]
        out[k] = {"success": len(ok) / len(ps), "steps": float(np.mean([p.steps for p in ps])),
                  "median_length": float(np.median([p.length for p in ok])) if ok else None,
                  "queries_per_s": starts / median(times[k])}
    a, b = plans.values()
    same = [x.success == y.success for x, y in zip(a, b, strict=True)]
    out["same_outcome"] = float(np.mean(same))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", type=Path, nargs="+", help="trained robot field folders")
    p.add_argument("--starts", type=int, default=300, help="random free starts per field")
    p.add_argument("--seed", type=int, default=1, help="seed of the starts")
    p.add_argument("--rounds", type=int, default=3, help="timed rounds per variant")
    args = p.parse_args()
    capture()
    command = rerun_command(__file__)
    rows = [compare(r, args.starts, args.seed, args.rounds) for r in args.runs]
    for r in rows:
        print(r, flush=True)
    header = ["field", "variant", "raw success", "mean steps", "median length (rad)",
              "certified queries/s", "same outcome"]
    table = [[r["run"], k, f"{r[k]['success']:.1%}", f"{r[k]['steps']:.1f}",
              "–" if r[k]["median_length"] is None else f"{r[k]['median_length']:.3f}",
              f"{r[k]['queries_per_s']:.1f}", f"{r['same_outcome']:.1%}"]
             for r in rows for k in VARIANTS]
    text = (f"# Straight-stretch descent steps: {machine()['cpu']}\n\nRe-run: "
            f"`{command}`\n\n{md_table(header, table)}\n")
    save_results(OUT / "descent_stride.json", {"command": command, "args": vars(args) | {
        "runs": [str(r) for r in args.runs]}, "rows": rows, "machine": machine()}, text)


if __name__ == "__main__":
    main()
