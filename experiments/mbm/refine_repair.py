"""Refinement from failures, before and after issue 43's repair, on trained MotionBenchMaker
fields: raw success after each round.

Per field (a ``train`` run folder the benchmark left in WORK/PROBLEM/field, its banks in
WORK/cache): ``refine_field`` for ``--rounds`` rounds of ``--starts`` fresh starts and
``--iterations`` of fine-tuning each, twice from the same field:
- **restart** (before issue 43): each fine-tuning starts from the training configuration as
  given, the data weight ×1 and the initial learning rate;
- **continue** (now): it continues where the training before it ended (``TrainingEnd``: the
  data weight its plateau escapes left, the learning rate its restores left).
After every round (and for the field itself, round 0) the raw certified success on the
benchmark's 11 queries (the request and 10 random starts, experiments/mbm/benchmark.toml's
stream) and ``--test`` more random starts, none of them a refinement start.

Run (the committed table; seed 0):
    .venv/bin/python experiments/mbm/refine_repair.py
"""

from __future__ import annotations

import argparse

import numpy as np
from dev_problems import add_output_args, begin, read_rows, write_summary

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import stamped
from cspace_geodesic.evaluation.problem_queries import query_starts
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.refine import RefineConfig, TrainingEnd, refine_field
from cspace_geodesic.training.run_folder import load_run_folder

ARMS = ("restart", "continue")
PROBLEMS = ("box-0001", "bookshelf_thin-0001", "cage-0003", "table_pick-0003",
            "bookshelf_tall-0004")
"""Four development problems (problems 1 and 3) and bookshelf_tall-0004, where the failure was
reported (issue 43)."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--problems", nargs="+", default=list(PROBLEMS))
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--starts", type=int, default=100, help="fresh starts a round")
    p.add_argument("--iterations", type=int, default=1000, help="fine-tuning a round")
    add_output_args(p, "refine_repair", threads=1)
    args = p.parse_args(argv)
    if min(args.rounds, args.starts, args.iterations, args.threads) < 1 or args.test < 0:
        p.error("--rounds, --starts, --iterations and --threads >= 1, --test >= 0 expected")
    return args


def raw_success(field, starts: np.ndarray) -> float:
    return float(np.mean([r.success for r in NeuralPlanner(field).plan_batch(starts)]))


def measure(name: str, args: argparse.Namespace) -> dict:
    """Both arms on one field: the test success after each round."""
    run = load_run_folder(args.work / name / "field")
    domain = run.field.domain
    test = query_starts(domain, 10, 0, args.test)
    banked = run.training_domain(args.work / "cache", progress=False)
    train = run.field.config
    result = run.summary["train_result"]
    ended = TrainingEnd.of(len(result.get("escapes") or ()), result.get("learning_rate"), train)
    row = {"problem": name, "status": "ok", "test_starts": len(test),
           "end": {"data_scale": ended.data_scale, "learning_rate": ended.learning_rate},
           "initial_learning_rate": train.learning_rate, "round_0": raw_success(run.field, test)}
    for arm in ARMS:
        field, data, success, rounds = run.field, run.dataset, [], []
        end = None if arm == "restart" else ended
        for k in range(args.rounds):  # one round at a time: the test after each
            config = RefineConfig(rounds=1, starts=args.starts, iterations=args.iterations,
                                  seed=train.seed + k)
            field, data, (record,) = refine_field(field, banked, data, train, config,
                                                  progress=False, end=end)
            if end is not None and record.get("weight_data") is not None:
                end = TrainingEnd(record["weight_data"] / train.weight_data,
                                  record["learning_rate"])
            success.append(raw_success(field, test))
            rounds.append(record)
        row[arm] = {"test": success, "rounds": rounds}
    return row


def summary(rows: list[dict]) -> tuple[dict, str]:
    """Test raw success per round and arm, per field and as a mean."""
    ok = [r for r in rows if r.get("status") == "ok"]
    rounds = max((len(r[ARMS[0]]["test"]) for r in ok), default=0)
    head = " | ".join(f"round {k}" for k in range(1, rounds + 1))
    lines = [f"| field | data weight, learning rate at the end of training | arm | round 0 | "
             f"{head} | round {rounds} fresh starts |", "|---|---|---|---|" +
             "---|" * rounds + "---|"]
    for r in ok:
        for arm in ARMS:
            fresh = r[arm]["rounds"][-1]["raw_success"] if r[arm]["rounds"] else float("nan")
            lines.append(f"| {r['problem']} | ×{r['end']['data_scale']:g}, "
                         f"{r['end']['learning_rate']:g} | {arm} | {100 * r['round_0']:.0f}% | "
                         + " | ".join(f"{100 * v:.0f}%" for v in r[arm]["test"])
                         + f" | {100 * fresh:.0f}% |")
    mean = {arm: [float(np.mean([r[arm]["test"][k] for r in ok])) for k in range(rounds)]
            for arm in ARMS}
    base = float(np.mean([r["round_0"] for r in ok])) if ok else float("nan")
    for arm in ARMS:
        lines.append(f"| mean of {len(ok)} | | {arm} | {100 * base:.1f}% | "
                     + " | ".join(f"{100 * v:.1f}%" for v in mean[arm]) + " | |")
    return {"problems": len(ok), "round_0": base, "mean": mean}, "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    command = begin(args, __file__, argv)
    if not args.summary_only:
        for name in args.problems:
            if (args.out / f"{name}.json").is_file():
                continue
            row = stamped({**measure(name, args), "command": command},
                          {"rounds": args.rounds, "starts": args.starts,
                           "iterations": args.iterations, "test": args.test})
            write_json(args.out / f"{name}.json", row)
            print(f"{name}: round 0 {100 * row['round_0']:.0f}%; " + "; ".join(
                f"{arm} " + " ".join(f"{100 * v:.0f}" for v in row[arm]["test"])
                for arm in ARMS), flush=True)
    rows = read_rows(args.out, "*-*.json")
    result, text = summary(rows)
    write_summary(args.out, command, rows,
                  f"Refinement from failures: restart against continue "
                  f"({result['problems']} MBM fields)",
                  f"Raw certified success on the benchmark's 11 queries and {args.test} more "
                  f"random starts after each round ({args.starts} fresh starts and "
                  f"{args.iterations} fine-tuning iterations a round); the last column is the "
                  f"last round's own fresh starts, before its fine-tuning.",
                  result, text, {"rounds": args.rounds})


if __name__ == "__main__":
    main()
