"""Soner field against the NTField speed model on a robot's C-space, with the same budget.

Both train on the same banks (sliced to --free / --boundary from the cached bank: the speed
model needs every drawn configuration's FCL clearance, tens of ms each on a 7-DOF arm), the same
OMPL data tuples, the same seed and the same fixed number of iterations; the Soner field with
the robot default weight 100 on its boundary term, the speed field with S* = s_const / d_max ·
clip(clearance, d_min, d_max) from the workspace clearance of the whole arm. Then both plan
(raw gradient descent, certified) from the same random free starts; per method: success, path
length, the clearance along certified paths, and for 2 joints the error against fast marching.

Run (committed results, seed 0):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/robots/speed_vs_soner_robots.py \
        robots/planar2.toml --workers 1
    OMP_NUM_THREADS=1 .venv/bin/python experiments/robots/speed_vs_soner_robots.py \
        robots/panda.toml --free 5000 --boundary 2500 --d-min 0.02 --d-max 0.1 --queries 30 \
        --path-planner RRTConnect --path-budget 20 --max-failures 20
Writes experiments/results/<robot>/speed_vs_soner.{json,md}.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.samples.bank import load_or_create_bank
from cspace_geodesic.samples.banked_domain import BankedDomain
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG
from cspace_geodesic.training.trainer import train_field

ROOT = Path(__file__).resolve().parents[2]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("robot", type=Path)
    p.add_argument("--free", type=int, default=20_000, help="free samples used (bank slice)")
    p.add_argument("--boundary", type=int, default=10_000, help="boundary samples used")
    p.add_argument("--bank-free", type=int, default=20_000, help="cached bank's free size")
    p.add_argument("--bank-boundary", type=int, default=10_000, help="cached bank's boundary")
    p.add_argument("--paths", type=int, default=10)
    p.add_argument("--path-planner", default="RRTstar")
    p.add_argument("--path-budget", type=float, default=2.0)
    p.add_argument("--max-failures", type=int, default=10)
    p.add_argument("--iterations", type=int, default=2000)
    p.add_argument("--d-min", type=float, default=0.1, help="speed model d_min (m)")
    p.add_argument("--d-max", type=float, default=0.2, help="speed model d_max (m)")
    p.add_argument("--queries", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="processes for OMPL data")
    return p.parse_args(argv)


def path_clearance(domain: CSpaceDomain, path: np.ndarray, spacing: float = 0.05) -> float:
    """Smallest workspace clearance (m) at points at most ``spacing`` rad apart on a path."""
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        pts.append(a + np.linspace(0, 1, k + 1)[1:, None] * (b - a))
    return float(domain.obstacle_distance(np.concatenate(pts)).min())


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    domain = CSpaceDomain.from_toml(args.robot)
    goal = domain.robot.goal
    full = load_or_create_bank(domain, args.bank_free, args.bank_boundary, args.seed)
    bank = dataclasses.replace(full, free=full.free[:args.free],
                               boundary=full.boundary[:args.boundary],
                               normals=full.normals[:args.boundary],
                               on_limits=full.on_limits[:args.boundary])
    data = ompl_path_data(domain, goal, PathDataConfig(
        paths=args.paths, budget=args.path_budget, planner=args.path_planner,
        max_failures=args.max_failures, seed=args.seed),
        workers=args.workers)
    base = ROBOT_TRAIN_CONFIG.replace(seed=args.seed, min_iterations=args.iterations,
                                      max_iterations=args.iterations, weight_soner=1.0)
    configs = {"soner": base.replace(weight_soner=100.0),
               "speed": base.replace(method="speed", speed_d_min=args.d_min,
                                     speed_d_max=args.d_max)}
    rng = np.random.default_rng(np.random.SeedSequence([args.seed, 4]))
    starts = domain.sample_interior(args.queries, rng)
    banked = BankedDomain(domain, bank)
    out: dict = {"robot": domain.name, "command": command, "goal": goal.tolist(),
                 "banks": {"free": args.free, "boundary": args.boundary},
                 "data": data.summary(), "methods": {}}
    for method, config in configs.items():
        print(f"[{domain.name}] train {method} ({args.iterations} iterations) ...", flush=True)
        t0 = time.perf_counter()
        field, result = train_field(banked, goal, FixedData(data.dataset), config)
        field = Field(model=field.model, domain=domain, goal=field.goal, config=field.config)
        seconds = time.perf_counter() - t0
        planner = NeuralPlanner(field)
        plans = [planner.plan(s) for s in tqdm(starts, desc=f"plan {method}", leave=False)]
        ok = [p for p in plans if p.success]
        clearances = [path_clearance(domain, p.path) for p in ok]
        row = {"train_seconds": seconds, "train": result.to_json(),
               "success_rate": len(ok) / len(plans),
               "failures": dict(Counter(p.failure.value for p in plans if p.failure)),
               "median_length": float(np.median([p.length for p in ok])) if ok else None,
               "median_min_clearance": float(np.median(clearances)) if ok else None,
               "min_clearance": float(np.min(clearances)) if ok else None,
               "per_query": [{"success": p.success, "length": p.length} for p in plans]}
        if domain.dim <= 2:
            m = fmm_metrics(field)
            row["fmm"] = m.to_json()
        out["methods"][method] = row
        print(f"[{domain.name}] {method}: success {row['success_rate']:.0%}, median length "
              f"{row['median_length']}, median min clearance {row['median_min_clearance']}",
              flush=True)
    both = [k for k in range(len(starts)) if all(out["methods"][m]["per_query"][k]["success"]
                                                  for m in configs)]
    ratio = [out["methods"]["speed"]["per_query"][k]["length"]
             / out["methods"]["soner"]["per_query"][k]["length"] for k in both]
    out["both_succeeded"] = len(both)
    out["median_length_ratio_speed_over_soner"] = float(np.median(ratio)) if ratio else None
    results = ROOT / "experiments" / "results" / domain.name
    write_json(results / "speed_vs_soner.json", stamped(out, vars(args)))
    write_atomic(results / "speed_vs_soner.md", lambda tmp: tmp.write_text(markdown(out)))
    print(markdown(out))


def markdown(out: dict) -> str:
    fmt = lambda v, spec: "—" if v is None else format(v, spec)  # noqa: E731
    lines = [f"# {out['robot']}: Soner field against the NTField speed model", "",
             f"Re-run: `{out['command']}`", "",
             f"Same banks ({out['banks']['free']} free / {out['banks']['boundary']} boundary), "
             f"the same {out['data']['paths']} OMPL paths, seed and iterations; raw "
             f"gradient-descent planning from the same {len(out['methods']['soner']['per_query'])}"
             " random free starts.", "",
             "| method | raw success | median length (rad) | median min clearance (m) | "
             "min clearance (m) | max abs error vs FMM | mean abs error vs FMM | train (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for method, row in out["methods"].items():
        fmm = row.get("fmm")
        lines.append(
            f"| {method} | {row['success_rate']:.0%} | {fmt(row['median_length'], '.3f')} | "
            f"{fmt(row['median_min_clearance'], '.3f')} | {fmt(row['min_clearance'], '.3f')} | "
            f"{fmt(fmm and fmm['metrics']['e_distance'], '.3f')} | "
            f"{fmt(fmm and fmm['metrics']['mean_abs_distance'], '.3f')} | "
            f"{row['train_seconds']:.0f} |")
    lines += ["", f"Both succeeded on {out['both_succeeded']} starts; there the median "
              f"speed / Soner path length ratio is "
              f"{fmt(out['median_length_ratio_speed_over_soner'], '.3f')}."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
