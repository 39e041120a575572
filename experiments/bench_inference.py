"""One configuration at a time: the field's d and ∇d through torch (the path before issue 42:
the goal-folded closed form, float32 and float64), its numpy reference and the compiled path
(field/fused_inference.py, what the descent now uses), per call; then whole sequential certified
queries (``NeuralPlanner.plan``: descent + proof) with the torch path against the compiled one.
All printed side by side in one run, the variants taking turns (bench_common.interleaved).

Per call: a Panda-sized field (7 joints, ResMLP 5 × 128; a fresh model, seed 0: the cost does
not depend on the weights' values), N = 1 (the descent's calls) and N = 100. Queries: the
trained field(s) given with ``--field`` (default: none, the per-call table only), ``--queries``
free starts drawn with seed 0, the same starts for both paths; their paths agree to float
rounding (checked: the largest waypoint difference is printed). One thread. Writes
experiments/results/bench_inference.json and .md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_inference.py \
        [--field runs/mbm/box-0001/field ...] [--queries 30]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from bench_common import interleaved, machine, md_table, median, save_results

from cspace_geodesic.core.provenance import capture, rerun_command
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.fused_inference import fused_goal_evaluator, numpy_goal_evaluator
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.planning.planner import NeuralPlanner

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results" / "bench_inference.json"


class TorchField(Field):
    """A field that answers through torch in float64 too: the descent's path before issue 42."""

    def _answer(self, goal, float64):
        return self._torch_answer(goal, float64)


def per_call_table(calls: int, rounds: int) -> tuple[list[dict], list[list]]:
    """µs per call of each evaluator at N = 1 and 100, and the largest difference to torch's
    float64 answer."""
    domain = CSpaceDomain.from_toml(ROOT / "robots" / "panda.toml")
    torch.manual_seed(0)
    field = TorchField(GeodesicModel(domain.bounds, 128, 5), domain, domain.robot.goal,
                       TrainConfig())
    rng = np.random.default_rng(0)
    evaluators = {"torch float32": field.evaluator(), "torch float64": field.evaluator(True),
                  "numpy float64": numpy_goal_evaluator(field.model, field.goal),
                  "compiled float64": fused_goal_evaluator(field.model, field.goal)}
    out, rows = [], []
    for n in (1, 100):
        x = domain.sample_interior(n, rng)
        reps = max(1, calls // n)
        for f in evaluators.values():
            f(x)  # warm (the compiled one loads or compiles here)

        def loop(f, x=x, reps=reps):
            return lambda: [f(x) for _ in range(reps)]

        times = interleaved({k: loop(f) for k, f in evaluators.items()}, rounds)
        us = {k: 1e6 * median(v) / reps for k, v in times.items()}
        d64, g64 = evaluators["torch float64"](x)
        diff = {k: float(max(np.abs(f(x)[0] - d64).max(), np.abs(f(x)[1] - g64).max()))
                for k, f in evaluators.items()}
        out.append({"n": n, "us_per_call": us, "max_abs_difference_vs_torch_float64": diff})
        rows.append([n, *(f"{us[k]:.0f}" for k in evaluators),
                     f"{us['torch float64'] / us['compiled float64']:.1f}×",
                     f"{diff['compiled float64']:.1e}"])
    return out, rows


def query_table(folders: list[Path], queries: int, rounds: int) -> tuple[list[dict], list[list]]:
    """Median ms of a sequential certified query per field, torch path against compiled."""
    out, rows = [], []
    for folder in folders:
        compiled = Field.load(folder)
        torch_field = TorchField(compiled.model, compiled.domain, compiled.goal, compiled.config)
        starts = compiled.domain.sample_interior(queries, np.random.default_rng(0))
        planners = {"torch": NeuralPlanner(torch_field), "compiled": NeuralPlanner(compiled)}
        plans = {k: [p.plan(s) for s in starts] for k, p in planners.items()}  # also warms up
        gap = max(float(np.abs(a.path - b.path).max()) if len(a.path) == len(b.path) else np.inf
                  for a, b in zip(plans["torch"], plans["compiled"], strict=True))
        per_start: dict[str, list[float]] = {k: [] for k in planners}
        for s in starts:
            t = interleaved({k: (lambda p=p, s=s: p.plan(s)) for k, p in planners.items()},
                            rounds)
            for k in planners:
                per_start[k].append(median(t[k]))
        ms = {k: 1e3 * median(v) for k, v in per_start.items()}
        success = {k: float(np.mean([r.success for r in v])) for k, v in plans.items()}
        out.append({"field": str(folder), "queries": queries, "median_ms": ms,
                    "success": success, "largest_waypoint_difference": gap})
        rows.append([f"`{folder}`", queries, f"{ms['torch']:.1f}", f"{ms['compiled']:.1f}",
                     f"{ms['torch'] / ms['compiled']:.2f}×", f"{gap:.1e}",
                     f"{100 * success['compiled']:.0f}%"])
    return out, rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=2000, help="calls per round (default 2000)")
    p.add_argument("--rounds", type=int, default=5, help="rounds (default 5; the median)")
    p.add_argument("--field", type=Path, nargs="*", default=[],
                   help="trained field folders for the query table")
    p.add_argument("--queries", type=int, default=30, help="starts per field (default 30)")
    args = p.parse_args(argv)
    if args.calls < 1 or args.rounds < 1 or args.queries < 1:
        p.error("--calls, --rounds and --queries must be >= 1")
    for folder in args.field:
        if not (folder / "model.pt").is_file():
            p.error(f"--field {folder}: no trained field there (model.pt missing)")
    capture()
    torch.set_num_threads(1)
    calls, call_rows = per_call_table(args.calls, args.rounds)
    queries, query_rows = query_table(args.field, args.queries, args.rounds)
    m = machine()
    text = "\n".join([
        "# One configuration at a time: torch against the compiled path", "",
        f"Re-run: `{rerun_command(__file__, argv)}` (seed 0). One thread; the variants take "
        f"turns, the median of {args.rounds} rounds.", "",
        "µs per call: d and ∇d of a Panda-sized field (7 joints, ResMLP 5 × 128) for N "
        "configurations at once.", "",
        md_table(["N", "torch float32 µs", "torch float64 µs (the descent's path before)",
                  "numpy float64 µs", "compiled float64 µs (Field's path at N ≤ 2: the descent's)",
                  "compiled speed-up over torch float64", "max |compiled − torch float64|"],
                 call_rows),
        *(["", "A sequential certified query (`NeuralPlanner.plan`: descent + proof), median ms "
           "over the starts:", "",
           md_table(["field", "starts", "torch path ms", "compiled path ms", "speed-up",
                     "largest waypoint difference (rad)", "raw success"], query_rows)]
          if query_rows else []),
        "", f"Machine: {m['cpu']}, load {m['load_average'][0]:.1f}.", ""])
    save_results(OUT, {"per_call": calls, "queries": queries, "machine": m,
                       "args": {k: str(v) for k, v in vars(args).items()}}, text)


if __name__ == "__main__":
    main()
