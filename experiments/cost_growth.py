"""Cost growth with the number of joints: planar2 (2), ur5 (6), panda (7).

Per robot, what each stage costs:

- sample banks: a fresh bank of ``--free`` / ``--boundary`` samples (temporary cache), its
  rates, and the time they imply for the pipeline's 20000 / 10000;
- OMPL data: planar2 measured fresh here (the pipeline's 10 RRT* paths of 2 s, one worker);
  ur5 and panda as recorded by their pipeline runs (experiments/results/<robot>/train.json:
  tens of seconds of RRT* / RRTConnect per path, too long to repeat here);
- training: iterations per second now (``--iterations`` fixed iterations on the robot's banked
  domain and its pipeline data, ``training_step`` autograd and closed_form side by side) and
  the 2000-iteration time they imply, next to the pipeline's recorded time (autograd, at the
  time; none of those runs met the convergence rule within 2000 iterations);
- query: a raw neural plan with certification, sequential and batched (``--queries`` starts),
  next to the median time the pipeline's comparison recorded (before issue 7);
- the field alone: seconds per call and per point for batches of 1 to 10000 points.

Writes experiments/results/cost_growth.json and .md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/cost_growth.py
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from bench_common import machine, md_table, median, save_results

from cspace_geodesic.core.provenance import capture
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.samples.bank import load_or_create_bank
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.training.robot import load_robot_field
from cspace_geodesic.training.trainer import train_field

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
COMMAND = "OMP_NUM_THREADS=1 .venv/bin/python experiments/cost_growth.py"
ROBOTS = ("planar2", "ur5", "panda")
PIPELINE_BANK = (20_000, 10_000)
BATCHES = (1, 10, 100, 1000, 10_000)


def recorded(robot: str) -> dict:
    """What the robot pipeline recorded (experiments/results/<robot>/)."""
    folder = OUT / robot
    train = json.loads((folder / "train.json").read_text())
    cmp = json.loads((folder / "compare.json").read_text())
    neural = next(r for r in cmp["rows"] if r["method"] == "neural")
    return {"source": f"experiments/results/{robot}/train.json, compare.json",
            "pipeline_command": train["command"], "data_seconds": train["seconds"]["data"],
            "data_from_cache": train["data"]["from_cache"], "data_paths": train["data"]["paths"],
            "train_seconds": train["seconds"]["train"],
            "train_iterations": train["train_result"]["iterations"],
            "train_converged": train["train_result"]["converged"],
            "train_iterations_per_second": train["train_result"]["iterations_per_second"],
            "query_median_seconds": neural["median_seconds"], "queries": len(cmp["starts"])}


def training_rates(domain: CSpaceDomain, bank, data: Dataset, iterations: int, rounds: int,
                   device: str) -> dict[str, float]:
    rates: dict[str, list[float]] = {"autograd": [], "closed_form": []}
    for _ in range(rounds):
        for step in rates:
            cfg = TrainConfig(seed=0, min_iterations=iterations, max_iterations=iterations,
                              weight_soner=100.0, training_step=step, device=device)
            _, res = train_field(BankedDomain(domain, bank), domain.robot.goal, FixedData(data),
                                 cfg, progress=False)
            rates[step].append(res.iterations_per_second)
    return {k: median(v) for k, v in rates.items()}


def field_costs(field, repeats: int) -> list[dict]:
    rng = np.random.default_rng(1)
    low, high = field.domain.bounds
    out = []
    for b in BATCHES:
        x = rng.uniform(low, high, size=(b, field.dim))
        reps = max(1, repeats * 100 // max(b, 100))
        row: dict = {"batch": b}
        for label, f64 in (("float32", False), ("float64", True)):
            field(x, float64=f64)
            t0 = time.perf_counter()
            for _ in range(reps):
                field(x, float64=f64)
            sec = (time.perf_counter() - t0) / reps
            row[label] = {"seconds_per_call": sec, "microseconds_per_point": 1e6 * sec / b}
        out.append(row)
    return out


def robot_row(robot: str, args: argparse.Namespace, tmp: Path) -> dict:
    domain = CSpaceDomain.from_toml(ROOT / "robots" / f"{robot}.toml")
    bank = load_or_create_bank(domain, args.free, args.boundary, seed=12345, cache_dir=tmp,
                               progress=False)
    free_rate = args.free / bank.seconds_free
    bound_rate = args.boundary / bank.seconds_boundary
    row = {"robot": robot, "dof": domain.dim, "bank": {
        "free": args.free, "boundary": args.boundary, "seconds_free": bank.seconds_free,
        "seconds_boundary": bank.seconds_boundary, "free_per_s": free_rate,
        "boundary_per_s": bound_rate,
        "implied_seconds_for_pipeline_bank": PIPELINE_BANK[0] / free_rate
        + PIPELINE_BANK[1] / bound_rate}}
    row["recorded"] = recorded(robot)
    if robot == "planar2" and args.planar2_data:
        t0 = time.perf_counter()
        data = ompl_path_data(domain, None, PathDataConfig(paths=10, budget=2.0), workers=1,
                              cache_dir=tmp, use_cache=False)
        row["data_measured"] = {"seconds": time.perf_counter() - t0, "paths": data.n_paths,
                                "points": data.n_points, "config": "10 RRT* paths, 2 s each"}
    run_dir = ROOT / "runs" / f"{robot}-pipeline"
    data = Dataset.load(run_dir / "data.npz")
    rates = training_rates(domain, bank, data, args.iterations, args.rounds, args.device)
    row["training"] = {"iterations": args.iterations, "iterations_per_second": rates,
                       "implied_seconds_2000": {k: 2000 / v for k, v in rates.items()}}
    field = load_robot_field(run_dir, device=args.device)
    starts = field.domain.sample_interior(args.queries, np.random.default_rng(0))
    planner = NeuralPlanner(field)
    seq = [planner.plan(s).seconds for s in starts]
    t0 = time.perf_counter()
    planner.plan_batch(starts)
    row["query"] = {"queries": args.queries, "sequential_median_seconds": median(seq),
                    "batched_seconds_per_query": (time.perf_counter() - t0) / args.queries}
    row["field_cost"] = field_costs(field, args.repeats)
    return row


def markdown(result: dict) -> str:
    m = result["machine"]
    rows = []
    for r in result["robots"]:
        rec, b, t, q = r["recorded"], r["bank"], r["training"], r["query"]
        data = (f"{r['data_measured']['seconds']:.0f} s (measured, {r['data_measured']['paths']}"
                f" paths)" if "data_measured" in r else
                f"{rec['data_seconds']:.0f} s (recorded, {rec['data_paths']} paths)")
        rows.append([
            f"{r['robot']} ({r['dof']})",
            f"{b['free_per_s']:.0f} free/s, {b['boundary_per_s']:.0f} boundary/s → "
            f"{b['implied_seconds_for_pipeline_bank']:.0f} s",
            data,
            f"{rec['train_seconds']:.0f} s ({rec['train_iterations_per_second']:.1f} it/s, "
            f"converged: {rec['train_converged']})",
            f"{t['iterations_per_second']['autograd']:.1f} → "
            f"{t['iterations_per_second']['closed_form']:.1f} it/s "
            f"({t['implied_seconds_2000']['closed_form']:.0f} s)",
            f"{rec['query_median_seconds']:.3f} s",
            f"{q['sequential_median_seconds']:.3f} s / {q['batched_seconds_per_query']:.4f} s"])
    head = ["robot (joints)", "sample banks (20000 / 10000)", "OMPL data",
            "training 2000 it, recorded", "training now: autograd → closed form (2000 it)",
            "query, recorded", "query now: sequential / batched"]
    cost_rows = [[f"{r['robot']} ({r['dof']}), {p}"]
                 + [f"{c[p]['microseconds_per_point']:.1f}" for c in r["field_cost"]]
                 for r in result["robots"] for p in ("float32", "float64")]
    return "\n".join([
        f"# Cost growth with the number of joints: {m['cpu']}, {m['torch_threads']} thread(s), "
        f"torch {m['torch']}", "", f"Re-run: `{result['command']}`", "",
        md_table(head, rows), "",
        "Field query cost (µs per point, closed form; float32 the default, float64 what the "
        "planner uses) against batch size:", "",
        md_table(["robot"] + [str(b) for b in BATCHES], cost_rows), ""])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=list(ROBOTS))
    p.add_argument("--device", default="cpu", help="training and field device (FCL: CPU)")
    p.add_argument("--free", type=int, default=1000, help="fresh bank: free samples")
    p.add_argument("--boundary", type=int, default=300, help="fresh bank: boundary samples")
    p.add_argument("--iterations", type=int, default=60, help="training iterations per run")
    p.add_argument("--rounds", type=int, default=2, help="interleaved training rounds")
    p.add_argument("--queries", type=int, default=20)
    p.add_argument("--repeats", type=int, default=20, help="field calls per batch size (×)")
    p.add_argument("--no-planar2-data", dest="planar2_data", action="store_false",
                   help="skip the fresh planar2 OMPL data (about half a minute)")
    p.add_argument("--out", type=Path, default=OUT / "cost_growth.json")
    args = p.parse_args()
    capture()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="cost-growth-") as tmp:
        robots = []
        for robot in args.robots:
            robots.append(robot_row(robot, args, Path(tmp)))
            print(json.dumps(robots[-1]["training"]), flush=True)
    result = {"machine": machine(args.device), "command": COMMAND,
              "args": {k: str(v) for k, v in vars(args).items()}, "robots": robots}
    save_results(args.out, result, markdown(result))


if __name__ == "__main__":
    main()
