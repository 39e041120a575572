"""Warm start against cold start on MotionBenchMaker problems (issue 42, item 3): does a field
that starts from the robot's prior (training/prior.py: the scene-free all-pairs field, trained
once) reach the same raw success in fewer iterations than one that starts from fresh weights?

Per problem: import, banks and data from the cache of the benchmark's runs (WORK/cache), then
``train``'s default training twice, cold and warm (``initial`` = the prior's weights), both
with the descent selection's checks every ``--every`` iterations to ``--cap``; the checks'
validation success (50 fixed random starts) is the curve, and the kept state's raw certified
success on the benchmark's 11 queries and ``--test`` more random starts is the test. The
summary gives the mean curve of each arm, the iterations at which each arm first reaches the
cold arm's best validation success, and the test success of the kept states.

Run (the committed table; seed 0, problem 1 of four scenarios: chosen on the development row):
    .venv/bin/python experiments/mbm/warm_start.py
"""

from __future__ import annotations

import argparse
import time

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
from cspace_geodesic.evaluation.problem_queries import query_starts
from cspace_geodesic.planning.descent_check import validator_for
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.training.prior import prior_weights
from cspace_geodesic.training.robot import train_robot

ARMS = ("cold", "warm")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_training_args(p)
    add_output_args(p, "warm_start", threads=2)
    args = p.parse_args(argv)
    check_training_args(p, args)
    return args


def measure(problem: dict, args: argparse.Namespace) -> dict:
    """Both arms of one problem: their check curves and the test success of the kept states."""
    ready = setup(problem, args)
    if isinstance(ready, str):
        return {"problem": problem["name"], "status": ready}
    domain, data, train = ready
    prior = prior_weights(domain, train, args.work / "cache", progress=False)
    test = query_starts(domain, 10, 0, args.test)
    row = {"problem": problem["name"], "scenario": problem["scenario"], "status": "ok",
           "test_starts": len(test)}
    for arm in ARMS:
        t0 = time.perf_counter()
        run = train_robot(domain, data, train, cache_dir=args.work / "cache", progress=False,
                          validator=validator_for(domain, domain.robot.goal, train),
                          initial=prior if arm == "warm" else None)
        plans = NeuralPlanner(run.field).plan_batch(test)
        row[arm] = {"checks": [list(c) for c in run.result.selection],
                    "kept": run.result.selected_iteration,
                    "test": float(np.mean([r.success for r in plans])),
                    "train_seconds": run.seconds["train"],
                    "seconds": time.perf_counter() - t0}
    return row


def first_reach(checks: list, target: float) -> int | None:
    """The first check iteration whose validation success is at least ``target``."""
    return next((int(it) for it, score in checks if score >= target - 1e-12), None)


def summary(rows: list[dict]) -> tuple[dict, str]:
    """Mean check curves per arm, the iterations to the cold arm's best, the kept tests."""
    ok = [r for r in rows if r["status"] == "ok"]
    its = sorted({int(it) for r in ok for it, _ in r["cold"]["checks"]})
    curve = [{"iteration": it, **{arm: float(np.mean([dict(r[arm]["checks"]).get(it, np.nan)
                                                     for r in ok])) for arm in ARMS}}
             for it in its]
    reach = []
    for r in ok:
        target = max(s for _, s in r["cold"]["checks"])
        reach.append({"problem": r["problem"], "target": target,
                      **{arm: first_reach(r[arm]["checks"], target) for arm in ARMS},
                      **{f"{arm}_test": r[arm]["test"] for arm in ARMS}})
    result = {"problems": len(ok), "curve": curve, "reach": reach,
              "test": {arm: float(np.mean([r[arm]["test"] for r in ok])) for arm in ARMS}}
    lines = ["| iteration | cold: validation raw | warm: validation raw |", "|---|---|---|"]
    lines += [f"| {c['iteration']} | {100 * c['cold']:.1f}% | {100 * c['warm']:.1f}% |"
              for c in curve]
    lines += ["", "| problem | cold's best validation | cold reaches it at | warm reaches it "
              "at | test raw, cold | test raw, warm |", "|---|---|---|---|---|---|"]
    for r in reach:
        lines.append(f"| {r['problem']} | {100 * r['target']:.0f}% | {r['cold']} | "
                     f"{r['warm'] if r['warm'] is not None else 'never'} | "
                     f"{100 * r['cold_test']:.1f}% | {100 * r['warm_test']:.1f}% |")
    t = result["test"]
    lines.append(f"| mean | | | | {100 * t['cold']:.1f}% | {100 * t['warm']:.1f}% |")
    return result, "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    command = begin(args, __file__, argv)
    problems = dev_problems(args)
    if not args.summary_only:
        for problem in problems:
            if (args.out / f"{problem['name']}.json").is_file():
                continue
            row = stamped({**measure(problem, args), "command": command},
                          {"every": args.every, "cap": args.cap, "test": args.test,
                           "threads": args.threads})
            write_json(args.out / f"{row['problem']}.json", row)
            print(f"{row['problem']}: " + ", ".join(
                f"{arm} test {100 * row[arm]['test']:.0f}%" for arm in ARMS if arm in row),
                flush=True)
    rows = read_rows(args.out, "*-*.json")
    result, text = summary(rows)
    write_summary(args.out, command, rows,
                  f"Warm start from the robot's prior against cold start ({result['problems']} MBM "
                  f"problems)",
                  f"Validation raw = the descent selection's checks (50 fixed random starts) every "
                  f"{args.every} iterations to {args.cap}; test raw = the kept state's raw "
                  f"certified success on the benchmark's 11 queries and {args.test} more random "
                  f"starts.",
                  result, text, {"every": args.every, "cap": args.cap})


if __name__ == "__main__":
    main()
