"""One configuration at a time: the field's d and ∇d from torch (today's path, the goal-folded
closed form of ``Field.evaluator``, float32 and float64) against the numpy evaluator
(field/numpy_inference.py, float64), per call and per batch, printed side by side in one run.

A Panda-sized field (7 joints, ResMLP 5 × 128; the weights of a fresh model, seed 0: the cost
does not depend on their values), one thread. A descent asks the field about 35 times a query
with one configuration (docs/speed.md), so the per-call time at N = 1 is what issue 42's
sequential query pays. Also the largest difference between the two answers. Writes
experiments/results/bench_inference.json and .md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_inference.py [--calls 2000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from bench_common import machine, md_table, median, save_results

from cspace_geodesic.core.provenance import capture, rerun_command
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.field.field import Field
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.field.numpy_inference import numpy_goal_evaluator

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results" / "bench_inference.json"


def per_call(evaluate, x: np.ndarray, calls: int, rounds: int) -> float:
    """Median over ``rounds`` of the mean seconds of one call ``evaluate(x)``."""
    evaluate(x)  # warm
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(calls):
            evaluate(x)
        times.append((time.perf_counter() - t0) / calls)
    return median(times)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=2000, help="calls per round (default 2000)")
    p.add_argument("--rounds", type=int, default=5, help="rounds (default 5; the median)")
    args = p.parse_args(argv)
    if args.calls < 1 or args.rounds < 1:
        p.error("--calls and --rounds must be >= 1")
    capture()
    torch.set_num_threads(1)
    domain = CSpaceDomain.from_toml(ROOT / "robots" / "panda.toml")
    torch.manual_seed(0)
    field = Field(GeodesicModel(domain.bounds, 128, 5), domain, domain.robot.goal, TrainConfig())
    rng = np.random.default_rng(0)
    torch32, torch64 = field.evaluator(), field.evaluator(float64=True)
    fast = numpy_goal_evaluator(field.model, field.goal)
    rows, out = [], []
    for n in (1, 100):
        x = domain.sample_interior(n, rng)
        t32 = per_call(torch32, x, max(1, args.calls // n), args.rounds)
        t64 = per_call(torch64, x, max(1, args.calls // n), args.rounds)
        tnp = per_call(fast, x, max(1, args.calls // n), args.rounds)
        d64, g64 = torch64(x)
        dnp, gnp = fast(x)
        diff = float(max(np.abs(d64 - dnp).max(), np.abs(g64 - gnp).max()))
        out.append({"n": n, "torch_float32_s": t32, "torch_float64_s": t64, "numpy_s": tnp,
                    "speedup_vs_float32": t32 / tnp, "max_abs_difference_vs_float64": diff})
        rows.append([n, f"{1e6 * t32:.0f}", f"{1e6 * t64:.0f}", f"{1e6 * tnp:.0f}",
                     f"{t32 / tnp:.1f}×", f"{diff:.1e}"])
    text = "\n".join([
        "# One configuration at a time: torch against numpy", "",
        f"Re-run: `{rerun_command(__file__, argv)}` (seed 0). A Panda-sized field (7 joints, "
        "ResMLP 5 × 128), one thread; µs per call (the median of "
        f"{args.rounds} rounds), d and ∇d for N configurations at once.", "",
        md_table(["N", "torch float32 (today's descent) µs", "torch float64 µs", "numpy float64 µs",
                  "numpy speed-up over float32", "max |difference| vs torch float64"], rows),
        "", f"Machine: {machine()['cpu']}, load {machine()['load_average'][0]:.1f}.", ""])
    save_results(OUT, {"rows": out, "machine": machine(), "args": vars(args)}, text)


if __name__ == "__main__":
    main()
