"""OMPL on the certification's checker, this code against a baseline commit: RRTConnect, RRT*,
the data paths of one goal and the certified neural planner (panda).

The queries of the comparisons: RRTConnect (5 s budget, simplified 0.5 s: the configuration of
bench_planning.py and the comparison) and RRT* (``--rrtstar-budget`` s, simplified) from random
free starts (seed 0) to the robot's goal; the 10 data paths of that goal (the roadmap, the
default of ``PathDataConfig``; nothing cached); the neural planner of bench_planning.py
(``runs/panda-pipeline``: ``--neural`` starts planned one by one, 100 as one batch; certified
queries per second; plans compared with the baseline's). Each (variant, task) runs in a process
of its own, the baseline with ``git archive BASELINE cspace_geodesic`` first on ``PYTHONPATH``,
the variants taking turns task by task, so both see the same machine. Counted per OMPL run:
the Domain's motion checks (``segment_valid`` calls) and configurations checked (``contains``,
the motions' points included), so RRT* under a fixed budget reports how many motions per
second it checked. Writes experiments/results/bench_ompl.json and .md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_ompl.py [--baseline 94fc2da]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_common import machine, md_table, median, save_results

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
TASKS = ("neural", "rrtconnect", "rrtstar", "data")


def child(task: str, robot: Path, queries: int, budget: float) -> dict:
    """One task in this process (the package on ``sys.path``: this code or the baseline's)."""
    import torch

    from cspace_geodesic.data.goal_paths import PathDataConfig, ompl_path_data
    from cspace_geodesic.domains.cspace import CSpaceDomain
    from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner

    torch.set_num_threads(1)

    class Counting(CSpaceDomain):
        motions = states = 0

        def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
            self.motions += len(a)
            return super().segment_valid(a, b)

        def contains(self, x: np.ndarray) -> np.ndarray:
            self.states += len(x)
            return super().contains(x)

    if task == "neural":
        return neural(queries)
    import cspace_geodesic.reference.ompl as ompl_module

    validator = ompl_module._DomainMotionValidator
    check_motion = validator.checkMotion
    timed = {"motions": 0, "seconds": 0.0}

    def counted(self, a, b):  # noqa: ANN001 (OMPL states)
        t0 = time.perf_counter()
        ok = check_motion(self, a, b)
        timed["motions"] += 1
        timed["seconds"] += time.perf_counter() - t0
        return ok

    validator.checkMotion = counted  # OMPL's motion checks, timed (both versions have it)
    domain = Counting.from_toml(robot)
    goal = domain.robot.goal
    if task == "data":
        t0 = time.perf_counter()
        data = ompl_path_data(domain, None, PathDataConfig(paths=10, seed=0), use_cache=False)
        return {"seconds": time.perf_counter() - t0, "paths": data.n_paths,
                "failures": data.failures}
    starts = domain.sample_interior(queries, np.random.default_rng(0))
    planner, rows = OmplPlanner(domain), []
    for i, s in enumerate(starts):
        motions, states = timed["motions"], domain.states
        motion_seconds = timed["seconds"]
        config = (OmplConfig(planner="RRTConnect", budget=5.0, seed=i) if task == "rrtconnect"
                  else OmplConfig(planner="RRTstar", budget=budget, seed=i))
        r = planner.plan(s, goal, config)
        rows.append({"seconds": r.seconds, "exact": r.exact,
                     "length": r.length if r.exact else None,
                     "motions": timed["motions"] - motions, "states": domain.states - states,
                     "motion_seconds": timed["seconds"] - motion_seconds})
    return {"queries": rows}


def neural(sequential: int) -> dict:
    """Certified neural queries per second, sequential and one batch of 100 (the field and starts
    of bench_planning.py), and the plans' failures and lengths."""
    from cspace_geodesic.planning.planner import NeuralPlanner
    from cspace_geodesic.training.robot import load_robot_field

    field = load_robot_field(ROOT / "runs" / "panda-pipeline", robot=ROOT / "robots" / "panda.toml")
    starts = field.domain.sample_interior(100, np.random.default_rng(0))
    planner = NeuralPlanner(field)
    planner.plan_batch(starts[:5])  # warm-up
    t0 = time.perf_counter()
    seq = [planner.plan(s) for s in starts[:sequential]]
    t1 = time.perf_counter()
    bat = planner.plan_batch(starts)
    t2 = time.perf_counter()
    return {"sequential_per_second": sequential / (t1 - t0),
            "batch_100_per_second": 100 / (t2 - t1),
            "plans": [[str(r.failure), r.steps, round(r.length, 9)] for r in seq + bat]}


def run_child(task: str, source: Path | None, args: argparse.Namespace) -> dict:
    """``child`` in a new process; ``source``: a folder holding the baseline package."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    if source is not None:
        env["PYTHONPATH"] = str(source)
    cmd = [sys.executable, __file__, "--child", task, "--robot", str(args.robot),
           "--neural", str(args.neural),
           "--rrtconnect", str(args.rrtconnect), "--rrtstar", str(args.rrtstar),
           "--rrtstar-budget", str(args.rrtstar_budget)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True,
                          cwd=Path(__file__).parent)
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary(task: str, out: dict) -> dict:
    """Medians, successes and check rates of one variant's task."""
    if task in ("data", "neural"):
        return out
    q = out["queries"]
    seconds = sum(r["seconds"] for r in q)
    lengths = [r["length"] for r in q if r["length"] is not None]
    return {"queries": len(q), "exact": sum(r["exact"] for r in q),
            "seconds_median": median([r["seconds"] for r in q]), "seconds_total": seconds,
            "mean_length": float(np.mean(lengths)) if lengths else None,
            "motions_per_second": sum(r["motions"] for r in q) / seconds,
            "states_per_second": sum(r["states"] for r in q) / seconds,
            "ms_per_motion_check": 1e3 * sum(r.get("motion_seconds", 0.0) for r in q)
            / max(1, sum(r["motions"] for r in q))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", type=Path, default=ROOT / "robots" / "panda.toml")
    p.add_argument("--baseline", default="94fc2da", help="commit measured against this code")
    p.add_argument("--neural", type=int, default=30, help="neural queries planned one by one")
    p.add_argument("--rrtconnect", type=int, default=10, help="RRTConnect queries")
    p.add_argument("--rrtstar", type=int, default=6, help="RRT* queries")
    p.add_argument("--rrtstar-budget", type=float, default=2.0, help="RRT* budget (s)")
    p.add_argument("--tasks", nargs="+", choices=TASKS, default=list(TASKS),
                   help="what to time (neural needs the field runs/panda-pipeline)")
    p.add_argument("--child", choices=TASKS, help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, default=OUT / "bench_ompl.json")
    args = p.parse_args()
    if args.child:
        queries = {"neural": args.neural, "rrtconnect": args.rrtconnect,
                   "rrtstar": args.rrtstar}.get(args.child, 0)
        print(json.dumps(child(args.child, args.robot, queries, args.rrtstar_budget)))
        return
    from cspace_geodesic.core.provenance import capture, rerun_command

    capture()
    commit = subprocess.run(["git", "rev-parse", "--short", args.baseline], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.strip()
    result: dict = {"machine": machine("cpu"), "command": rerun_command(__file__),
                    "baseline": commit,
                    "args": {k: str(v) for k, v in vars(args).items() if k != "child"}}
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", commit, "cspace_geodesic"], cwd=ROOT,
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        for task in args.tasks:
            result[task] = {}
            for name, source in ((f"baseline {commit}", Path(tmp)), ("this code", None)):
                result[task][name] = summary(task, run_child(task, source, args))
                print(task, name, result[task][name], flush=True)
    if "neural" in result:
        plans = [v["plans"] for v in result["neural"].values()]
        result["neural_plans_identical"] = sum(a == b for a, b in zip(*plans, strict=True))
        result["neural_plans_compared"] = len(plans[0])
    save_results(args.out, result, markdown(result))


def markdown(r: dict) -> str:
    m, base = r["machine"], f"baseline {r['baseline']}"
    rows = []
    if "neural" in r:
        old, new = r["neural"][base], r["neural"]["this code"]
        wins = [sum(p[0] == "None" for p in v["plans"]) for v in (old, new)]
        rows += [[f"certified neural query, {label}", f"plans = baseline's: "
                  f"{r['neural_plans_identical']}/{r['neural_plans_compared']}; successes of "
                  f"them {wins[0]} → {wins[1]}",
                  f"{1 / old[key]:.4f} → {1 / new[key]:.4f} (**{new[key] / old[key]:.2f}×**)",
                  "–", "–", "–", "–"]
                 for label, key in (("sequential", "sequential_per_second"),
                                    ("batch of 100", "batch_100_per_second"))]
    for task, label in (("rrtconnect", "RRTConnect 5 s (simplified 0.5 s)"),
                        ("rrtstar", f"RRT* {r['args']['rrtstar_budget']} s (simplified)")):
        if task not in r:
            continue
        old, new = r[task][base], r[task]["this code"]
        rows.append([label, f"{old['exact']}/{old['queries']} → {new['exact']}/{new['queries']}",
                     f"{old['seconds_median']:.2f} → {new['seconds_median']:.2f} "
                     f"(**{old['seconds_median'] / new['seconds_median']:.2f}×**)",
                     f"{old['motions_per_second']:.0f} → {new['motions_per_second']:.0f} "
                     f"(**{new['motions_per_second'] / old['motions_per_second']:.2f}×**)",
                     f"{old.get('ms_per_motion_check', float('nan')):.3f} → "
                     f"{new.get('ms_per_motion_check', float('nan')):.3f}",
                     f"{old['states_per_second']:.0f} → {new['states_per_second']:.0f}",
                     f"{old['mean_length'] or float('nan'):.2f} → "
                     f"{new['mean_length'] or float('nan'):.2f}"])
    if "data" in r:
        old, new = r["data"][base], r["data"]["this code"]
        rows.append(["data paths of the goal (roadmap, 10 paths)",
                     f"{old['paths']} → {new['paths']} (failed starts {old['failures']} → "
                     f"{new['failures']})",
                     f"{old['seconds']:.1f} → {new['seconds']:.1f} "
                     f"(**{old['seconds'] / new['seconds']:.2f}×**)", "–", "–", "–", "–"])
    return "\n".join([
        f"# OMPL and data paths (panda): {base} → this code; {m['cpu']}, "
        f"{m['torch_threads']} thread(s)", "", f"Re-run: `{r['command']}`", "",
        md_table(["task", "exact (or paths)", "median s per query (× faster)",
                  "motion checks/s (×)", "ms per motion check", "configurations checked/s",
                  "mean length (rad)"], rows),
        "", "The baseline's motions are checked at points the resolution apart; this code's "
        "are proven (an exact path is certified by construction).", ""])


if __name__ == "__main__":
    main()
