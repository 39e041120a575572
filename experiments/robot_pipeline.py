"""One robot end to end: sample banks -> OMPL data -> train -> compare with OMPL (and FMM).

Run (the committed results; seed 0):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/robot_pipeline.py robots/planar2.toml
    OMP_NUM_THREADS=1 .venv/bin/python experiments/robot_pipeline.py robots/ur5.toml
    OMP_NUM_THREADS=1 .venv/bin/python experiments/robot_pipeline.py robots/panda.toml
The demo (`make demo`) is the quick planar2 variant: --quick.

Writes the field to RUN_DIR (default runs/<robot>-pipeline) and the results to OUT (default
experiments/results/<robot>/): train.json, metrics.json (planar2: against FMM), compare.json,
compare.md, summary.md and, for 2 joints, field.png (field, FMM contours, OMPL data paths and the
neural plans of the comparison).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.comparison import CompareConfig, compare
from cspace_geodesic.evaluation.robot_metrics import fmm_metrics
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference
from cspace_geodesic.training.robot import (
    ROBOT_TRAIN_CONFIG,
    RobotDataConfig,
    default_convergence,
    train_robot,
    with_default_levers,
)

ROOT = Path(__file__).resolve().parents[1]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("robot", type=Path, help="robot config, e.g. robots/planar2.toml")
    p.add_argument("--paths", type=int, default=10, help="OMPL data paths K (default 10)")
    p.add_argument("--path-budget", type=float, default=2.0,
                   help="s per data path of an OMPL --path-planner")
    p.add_argument("--path-planner", default="roadmap",
                   help="planner of the data paths: roadmap (train's default) or an OMPL "
                        "planner (the committed results: RRTstar, RRTConnect for the panda)")
    p.add_argument("--max-failures", type=int, default=10,
                   help="data starts OMPL may fail on before giving up")
    p.add_argument("--free", type=int, default=20_000, help="free bank size")
    p.add_argument("--boundary", type=int, default=10_000, help="boundary bank size")
    p.add_argument("--iterations", type=int, default=2000, help="training iterations (fixed)")
    p.add_argument("--weight-soner", type=float, default=100.0,
                   help="Soner loss weight (default 100, as ROBOT_TRAIN_CONFIG)")
    p.add_argument("--queries", type=int, default=100, help="comparison queries")
    p.add_argument("--ompl-budget", type=float, default=5.0, help="RRT* budget per query (s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="processes for OMPL data and RRT*")
    p.add_argument("--no-levers", action="store_true",
                   help="without the default levers of 'train ROBOT.toml' (shell data paths, "
                        "goal-region banks where they apply): the committed results' setting")
    p.add_argument("--quick", action="store_true",
                   help="demo sizes: 6000/3000 banks, 1500 iterations, 10 queries, 1 s RRT*")
    p.add_argument("--run-dir", type=Path, default=None, help="field folder")
    p.add_argument("--out", type=Path, default=None, help="results folder")
    args = p.parse_args(argv)
    if args.quick:
        args.free, args.boundary, args.iterations = 6000, 3000, 1500
        args.queries, args.ompl_budget, args.path_budget = 10, 1.0, 1.0
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    domain = CSpaceDomain.from_toml(args.robot)
    name = domain.name
    run_dir = args.run_dir or ROOT / "runs" / f"{name}-pipeline{'-quick' if args.quick else ''}"
    out = args.out or (ROOT / "runs" / "demo-planar2" if args.quick
                       else ROOT / "experiments" / "results" / name)
    config = RobotDataConfig(n_free=args.free, n_boundary=args.boundary, bank_seed=args.seed,
                              data=PathDataConfig(paths=args.paths, budget=args.path_budget,
                                                  max_failures=args.max_failures,
                                                  planner=args.path_planner,
                                                  seed=args.seed))
    if not args.no_levers:  # what `train ROBOT.toml` adds (docs/raw-success.md)
        config = with_default_levers(domain, config)
    train = ROBOT_TRAIN_CONFIG.replace(seed=args.seed, min_iterations=args.iterations,
                                       max_iterations=args.iterations,
                                       weight_soner=args.weight_soner,
                                       convergence=default_convergence(config))
    t0 = time.perf_counter()
    print(f"[{name}] sample banks, OMPL data ({args.paths} paths), train "
          f"({args.iterations} iterations) ...", flush=True)
    run = train_robot(domain, config, train, workers=args.workers, progress=True)
    print(f"[{name}] banks {run.seconds['bank']:.0f} s, data {run.seconds['data']:.0f} s "
          f"({run.data.n_paths} paths, {run.data.n_points} points), train "
          f"{run.seconds['train']:.0f} s ({run.result.iterations_per_second:.1f} it/s)",
          flush=True)
    metrics = fmm_metrics(run.field) if domain.dim <= 2 else None
    if metrics:
        print(f"[{name}] against FMM: max |Δd| {metrics.metrics.e_distance:.4f} "
              f"({100 * metrics.e_distance_relative:.2f}% of {metrics.max_distance:.3f}), mean "
              f"{metrics.metrics.mean_abs_distance:.4f} "
              f"({100 * metrics.mean_distance_relative:.2f}%)", flush=True)
    run.save(run_dir, config, metrics=metrics.to_json() if metrics else None)
    print(f"[{name}] compare on {args.queries} queries (RRT* {args.ompl_budget:g} s) ...",
          flush=True)
    reference = robot_fmm_reference(domain) if domain.dim <= 2 else None
    cmp = compare(run.field, CompareConfig(queries=args.queries, seed=args.seed,
                                           ompl_budget=args.ompl_budget),
                  reference=reference, workers=args.workers)
    data_time = run.seconds.get("bank", 0.0) + run.seconds.get("data", 0.0)
    cmp.save(out, command, {"training_time": sum(run.seconds.values()), "data_time": data_time})
    write_json(out / "train.json", stamped({
        "robot": name, "command": command, "seconds_total": time.perf_counter() - t0,
        "seconds": run.seconds, "train_result": run.result.to_json(), "data": run.data.summary(),
        "robot_hash": run.robot_hash, "run_dir": str(run_dir),
        "machine": {"cpu": platform.processor() or platform.machine(),
                    "torch_threads": torch.get_num_threads()}}, vars(args)))
    if metrics:
        write_json(out / "metrics.json", stamped({**metrics.to_json(), "command": command},
                                                 vars(args)))
    summary = [f"# {name}: learned geodesic planning vs OMPL", "",
               f"Re-run: `{command}`", "",
               (f"- data: {args.paths} roadmap paths (one lazy roadmap, shortcut, proven)"
                if args.path_planner == "roadmap" else
                f"- data: {args.paths} OMPL {args.path_planner} paths ({args.path_budget:g} s "
                f"budget each, simplified)")
               + (f" and {config.shell.paths} short {config.shell.planner} shell paths"
                  if config.shell else "")
               + f", {run.data.n_points} points; banks {args.free} free / {args.boundary} boundary"
               + (f" and goal-region banks at {list(config.region.radii)} rad" if config.region
                  else ""),
               f"- training: {run.result.iterations} iterations (Soner weight "
               f"{args.weight_soner:g}) in {run.seconds['train']:.0f} s "
               f"({run.result.iterations_per_second:.1f} it/s, 1 thread, shared 2-core machine); "
               f"banks {run.seconds['bank']:.0f} s, OMPL data {run.seconds['data']:.0f} s"]
    if metrics:
        summary.append(f"- against FMM (256² grid): max |Δd| {metrics.metrics.e_distance:.4f} "
                       f"= {100 * metrics.e_distance_relative:.2f}% of the largest distance "
                       f"{metrics.max_distance:.3f}; mean |Δd| "
                       f"{metrics.metrics.mean_abs_distance:.4f} = "
                       f"{100 * metrics.mean_distance_relative:.2f}%")
    failures: dict[str, int] = {}
    for rec in cmp.records["neural"]:
        if rec["failure"]:
            failures[rec["failure"]] = failures.get(rec["failure"], 0) + 1
    summary += [f"- raw neural failures: {failures or 'none'}", "", cmp.markdown()]
    text = "\n".join(summary)
    write_atomic(out / "summary.md", lambda tmp: tmp.write_text(text))
    if domain.dim == 2:
        from cspace_geodesic.viz.robot_figure import robot_field_figure

        planner = NeuralPlanner(run.field)
        plans = [r.path for r in planner.plan_batch(cmp.starts[:20])]
        robot_field_figure(out / "field.png", run.field, run.data.paths, plans)
    print(text)
    print(f"[{name}] results -> {out}; field -> {run_dir} "
          f"({time.perf_counter() - t0:.0f} s in all)")


if __name__ == "__main__":
    main()
