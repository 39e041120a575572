"""The clearance-aware cost against the length on MotionBenchMaker problems (issue 43, item 1):
does a field taught T = min ∫ 1/S ds, S = clip(clearance / c_max, s_min, 1)
(data/clearance_cost.py), plan more raw descents than one taught the geodesic length?

Per problem and arm: import, banks and data paths from the benchmark's cache (WORK/cache), then
``train``'s default training to ``--cap`` iterations with the descent selection every
``--every``; the 'length' arm is ``train``'s default, the 'cost' arm adds
``RobotDataConfig.clearance_cost`` (c_max the ``--quantile`` of the free bank's clearance,
``--s-min``). The kept state plans the benchmark's 11 queries and ``--test`` more random starts:
raw certified success, failure reasons and how far from the goal they were cut, and the raw
paths' smallest clearance (median, 5 %). One JSON per problem and arm in OUT (so the arms can
run as two processes on the two cores); the kept field in WORK/PROBLEM/field-OUT-ARM.

Run (the committed table; seed 0, problem 1 of four scenarios: chosen on the development row):
    .venv/bin/python experiments/mbm/clearance_cost.py --arm length &
    .venv/bin/python experiments/mbm/clearance_cost.py --arm cost; wait
    .venv/bin/python experiments/mbm/clearance_cost.py --summary-only
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from dataclasses import replace

import numpy as np
from dev_problems import (
    add_output_args,
    add_training_args,
    begin,
    check_training_args,
    dev_problems,
    read_rows,
    setup,
    write_summary,
)

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import stamped
from cspace_geodesic.data.clearance_cost import ClearanceCostConfig
from cspace_geodesic.evaluation.path_metrics import path_clearance
from cspace_geodesic.evaluation.problem_queries import cut_goal_distance, query_starts
from cspace_geodesic.planning.descent_check import validator_for
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.training.robot import train_robot

ARMS = ("length", "cost")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--arm", choices=ARMS, help="the arm to run (both: one after the other)")
    add_training_args(p)
    p.add_argument("--quantile", type=float, default=0.5, help="c_max's clearance quantile")
    p.add_argument("--s-min", type=float, default=0.2, help="the speed at contact")
    p.add_argument("--seed", type=int, default=0, help="seed of banks, data and training")
    add_output_args(p, "clearance_cost", threads=1)
    args = p.parse_args(argv)
    check_training_args(p, args)
    return args


def arm_name(arm: str, args: argparse.Namespace) -> str:
    """'length', or the cost's with its quantile and speed at contact: 'cost q0.1 s0.5'."""
    return arm if arm == "length" else f"cost q{args.quantile:g} s{args.s_min:g}"


def measure(problem: dict, arm: str, args: argparse.Namespace) -> dict:
    """One arm of one problem: its checks, the kept state's test descents and their paths'
    clearance."""
    ready = setup(problem, args, args.seed)
    if isinstance(ready, str):
        return {"problem": problem["name"], "arm": arm, "status": ready}
    domain, data, train = ready
    if arm == "cost":
        data = replace(data, clearance_cost=ClearanceCostConfig(args.quantile, args.s_min))
    t0 = time.perf_counter()
    run = train_robot(domain, data, train, cache_dir=args.work / "cache", progress=False,
                      validator=validator_for(domain, domain.robot.goal, train))
    plans = NeuralPlanner(run.field).plan_batch(query_starts(domain, 10, args.seed, args.test))
    name = arm_name(arm, args)
    run.save(args.work / problem["name"] / f"field-{args.out.name}-{name.replace(' ', '-')}",
             data)
    goal = run.field.goal
    return {"problem": problem["name"], "scenario": problem["scenario"], "arm": name,
            "status": "ok", "cost": None if run.cost is None else
            {"c_max": run.cost.c_max, "s_min": run.cost.s_min},
            "checks": [list(c) for c in run.result.selection],
            "kept": run.result.selected_iteration, "test_starts": len(plans),
            "test": float(np.mean([r.success for r in plans])),
            "failures": dict(Counter(r.failure.value for r in plans if r.failure)),
            "cut_goal_distance": {f: [cut_goal_distance(r, goal) for r in plans
                                      if r.failure and r.failure.value == f]
                                  for f in ("collision", "local_minimum")},
            "clearance_mm": [1000 * path_clearance(domain, r.path) for r in plans if r.success],
            "lengths": [r.length if r.success else None for r in plans],
            "seconds": run.seconds, "wall_seconds": time.perf_counter() - t0}


def failures(row: dict) -> str:
    """'collision 16 (0.9), local_minimum 30 (1.4)': counts and, where recorded, the median
    distance (rad) of their cuts from the goal."""
    cuts = row.get("cut_goal_distance", {})
    return ", ".join(f"{k} {v}" + (f" ({np.median(cuts[k]):.2f})" if cuts.get(k) else "")
                     for k, v in sorted(row["failures"].items()))


def summary(rows: list[dict]) -> tuple[dict, str]:
    """Per problem and arm: test raw, kept check, failures, clearance; the arms' means."""
    by = {(r["problem"], r["arm"]): r for r in rows if r["status"] == "ok"}
    problems = sorted({p for p, _ in by})
    arms = sorted({a for _, a in by}, key=lambda a: (a != "length", a))
    both = [p for p in problems if all((p, a) in by for a in arms)]
    lines = ["| problem | arm | c_max (mm) | kept at | test raw | failures (median rad from the "
             "goal) | raw path clearance (mm): median, 5 % | data + train (min) |",
             "|---|---|---|---|---|---|---|---|"]
    for p in problems:
        for arm in arms:
            r = by.get((p, arm))
            if r is None:
                continue
            c = r["clearance_mm"]
            c_max = "–" if r["cost"] is None else f"{1000 * r['cost']['c_max']:.0f}"
            lines.append(
                f"| {p} | {arm} | {c_max} | {r['kept']} | {100 * r['test']:.1f}% | "
                f"{failures(r) or '–'} | "
                + (f"{np.median(c):.1f}, {np.percentile(c, 5):.1f}" if c else "–")
                + f" | {(r['seconds']['data'] + r['seconds']['train']) / 60:.1f} |")
    mean = {arm: float(np.mean([by[(p, arm)]["test"] for p in both])) if both else None
            for arm in arms}
    lines.append(f"| mean of {len(both)} (every arm) | | | | "
                 + " / ".join(f"{arm} {100 * v:.1f}%" for arm, v in mean.items()
                              if v is not None) + " | | | |")
    return {"problems": both, "test": mean}, "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    command = begin(args, __file__, argv)
    problems = dev_problems(args)
    if not args.summary_only:
        for problem in problems:
            for arm in ([args.arm] if args.arm else ARMS):
                file = args.out / f"{problem['name']}-{arm_name(arm, args).replace(' ', '-')}.json"
                if file.is_file():
                    continue
                row = stamped({**measure(problem, arm, args), "command": command},
                              {k: getattr(args, k) for k in ("every", "cap", "quantile", "s_min",
                                                             "test", "seed", "threads")})
                write_json(file, row)
                print(f"{problem['name']} {arm}: test {100 * row.get('test', 0):.0f}%",
                      flush=True)
    rows = read_rows(args.out, "*-*-*.json")
    result, text = summary(rows)
    write_summary(args.out, command, rows,
                  f"The clearance-aware cost against the length "
                  f"({len(result['problems'])} MBM problems)",
                  f"Test raw = the kept state's raw certified success on the benchmark's 11 "
                  f"queries and {args.test} more random starts (seed {args.seed}).",
                  result, text, {})


if __name__ == "__main__":
    main()
