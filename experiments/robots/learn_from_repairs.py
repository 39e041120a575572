"""Learning from the hybrid's repairs (``plan --hybrid --learn``) against ``refine DIR``, with
the same starts and the same fine-tuning budget, on held-out queries (issue 15, item 5).

Run (the committed tables; seed 0):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/learn_from_repairs.py robots/planar2.toml \
        --iterations 1500
    OMP_NUM_THREADS=1 .venv/bin/python experiments/learn_from_repairs.py robots/panda.toml

One field trained as ``train ROBOT.toml`` trains it (its default levers and roadmap data; a
fixed ``--iterations``; banks and data from the cache), then, each from that same field:

- **before**: raw certified success of the pure descent on ``--queries`` held-out random free
  starts (the seed stream of the levers study's queries);
- **learn**: the ``--starts`` fresh starts of refinement's first round (its seed stream, never
  the held-out queries) planned one at a time by the hybrid; each start whose descent failed
  and whose repair succeeded is learned before the next is planned (``learn_from_path`` on
  ``repair_segment``, ``--learn-iterations`` of fine-tuning: what ``plan --hybrid --learn``
  does); held-out success after every ``--every`` learned repairs;
- **trained on** (the control): as many fine-tuning iterations as learn spent, on the old data
  only: what the iterations alone do;
- **refine**: ``refine_field`` with one round of the same starts and as many fine-tuning
  iterations as learn spent in all (learned repairs × ``--learn-iterations``);
- **refine, defaults** (``--refine-default``): ``refine DIR``'s defaults (3 rounds of 100
  starts, 1000 iterations each), a larger budget.

Writes experiments/results/learn_from_repairs/<robot>.json and <robot>.md.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.data.goal_paths import PathDataConfig
from cspace_geodesic.data.shortcut import shortcut_paths
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.levers import held_out_queries
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.planning.refine import (
    RefineConfig,
    fine_tune,
    learn_from_path,
    refine_field,
    repair_segment,
    starts_rng,
)
from cspace_geodesic.training.robot import (
    ROBOT_TRAIN_CONFIG,
    RobotDataConfig,
    train_robot,
    with_default_levers,
)

ROOT = Path(__file__).resolve().parents[2]
LABELS = {"repair": "the repaired part", "whole": "the whole hybrid path",
          "shortcut": "the whole hybrid path, shortcut"}


def learned_path(label: str, domain: CSpaceDomain, raw, hybrid,
                 rng: np.random.Generator) -> np.ndarray | None:
    """What ``label`` learns of a hybrid plan (None: nothing, the descent succeeded or the
    repair failed)."""
    segment = repair_segment(raw, hybrid)
    if segment is None or label == "repair":
        return segment
    if label == "whole":
        return hybrid.path
    return shortcut_paths(domain, [hybrid.path], rng, rounds=30, prove=True)[0]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("robot", type=Path, help="robot config, e.g. robots/planar2.toml")
    p.add_argument("--seed", type=int, default=0, help="seed of everything")
    p.add_argument("--iterations", type=int, default=4000, help="training iterations (fixed)")
    p.add_argument("--paths", type=int, default=10, help="data paths K")
    p.add_argument("--queries", type=int, default=100, help="held-out random starts")
    p.add_argument("--starts", type=int, default=100,
                   help="fresh starts planned one by one (learn) and in refine's round")
    p.add_argument("--learn-iterations", type=int, default=300,
                   help="fine-tuning iterations per learned repair")
    p.add_argument("--labels", nargs="+", default=["repair"], choices=sorted(LABELS),
                   help="what of a repaired plan is learned: repair (the part the repair "
                        "planned, what --learn does), whole (descent and repair), shortcut "
                        "(the whole path shortcut); one learn row each (refine's budget "
                        "follows the first)")
    p.add_argument("--every", type=int, default=5,
                   help="held-out success after every this many learned repairs")
    p.add_argument("--refine-default", action="store_true",
                   help="also refine DIR's defaults (3 rounds x 100 starts x 1000 iterations)")
    p.add_argument("--out", type=Path, default=None, help="results folder")
    return p.parse_args(argv)


def held_out(field: Field, starts: np.ndarray) -> float:
    """Raw certified success of the pure descent from ``starts`` [N, dof]."""
    return float(np.mean([r.success for r in NeuralPlanner(field).plan_batch(starts)]))


def learn_one_by_one(run, starts: np.ndarray, queries: np.ndarray, args: argparse.Namespace,
                     label: str) -> dict:
    """``plan --hybrid --learn`` from each of ``starts`` in turn (learning ``label``);
    held-out success along."""
    field, data = run.field, run.trained_on
    rng = np.random.default_rng(np.random.SeedSequence([args.seed, 43]))
    planner = NeuralPlanner(field)
    learned, curve, points, outcomes = [], [], 0, {"raw": 0, "learned": 0, "repair_failed": 0}
    t0 = time.perf_counter()
    for s in tqdm(starts, desc=f"learn ({label})", leave=False):
        raw = planner.plan(s)
        hybrid = planner.plan_hybrid(s, raw=raw)
        segment = learned_path(label, field.domain, raw, hybrid, rng)
        if segment is None:
            outcomes["raw" if raw.success else "repair_failed"] += 1
            continue
        field, data, n = learn_from_path(field, run.training_domain, data, segment,
                                         field.config, args.learn_iterations, progress=False)
        planner = NeuralPlanner(field, repairs=planner)  # the roadmap carries over
        outcomes["learned"] += 1
        points += n
        learned.append(s)
        if outcomes["learned"] % args.every == 0:
            curve.append({"learned": outcomes["learned"],
                          "held_out_raw_success": held_out(field, queries)})
    seconds = time.perf_counter() - t0
    again = (float(np.mean([r.success for r in planner.plan_batch(np.array(learned))]))
             if learned else None)
    return {"field": field, "outcomes": outcomes, "points": points, "curve": curve,
            "iterations": outcomes["learned"] * args.learn_iterations, "seconds": seconds,
            "learned_starts_raw_success_after": again}


def refined(run, config: RefineConfig) -> tuple[Field, dict]:
    t0 = time.perf_counter()
    field, data, rounds = refine_field(run.field, run.training_domain, run.data.dataset,
                                       run.field.config, config, progress=False)
    return field, {"rounds": rounds, "seconds": time.perf_counter() - t0,
                   "points": len(data) - len(run.data.dataset),
                   "iterations": sum(r["iterations"] for r in rounds)}


def markdown(robot: str, result: dict, command: str) -> str:
    rows = result["rows"]
    lines = [f"# {robot}: learning from hybrid repairs against refine "
             f"({result['queries']} held-out queries, seed {result['seed']})", "",
             "| field | fine-tuning iterations | new paths | new points | held-out raw success "
             "| time (s) |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['iterations']} | {r['paths']} | {r['points']} | "
                     f"{100 * r['held_out_raw_success']:.0f}% | {r['seconds']:.0f} |")
    lines.append("")
    for label, learn in result["learn"].items():
        curve = ", ".join(f"{c['learned']}: {100 * c['held_out_raw_success']:.0f}%"
                          for c in learn["curve"])
        after = learn["learned_starts_raw_success_after"]
        lines += [f"Learn {LABELS[label]}, {result['starts']} fresh starts one by one: "
                  f"{learn['outcomes']['raw']} planned raw (nothing learned), "
                  f"{learn['outcomes']['learned']} repaired and learned, "
                  f"{learn['outcomes']['repair_failed']} not repaired. Held-out raw success "
                  f"after k learned repairs: {curve or '-'}. Raw success from the learned "
                  f"starts after all the learning: "
                  + ("-" if after is None else f"{100 * after:.0f}%") + ".", ""]
    lines += ["Re-run:", "", "```bash", command, "```", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    domain = CSpaceDomain.from_toml(args.robot)
    out = args.out or ROOT / "experiments" / "results" / "learn_from_repairs"
    out.mkdir(parents=True, exist_ok=True)
    data = PathDataConfig(paths=args.paths, seed=args.seed)
    config = with_default_levers(domain, RobotDataConfig(bank_seed=args.seed, data=data))
    train = ROBOT_TRAIN_CONFIG.replace(seed=args.seed, min_iterations=args.iterations,
                                       max_iterations=args.iterations)
    run = train_robot(domain, config, train, progress=True)
    queries = held_out_queries(domain, args.queries, args.seed)
    # the starts that refinement's first round draws
    starts = domain.sample_interior(args.starts, starts_rng(args.seed))
    before = held_out(run.field, queries)
    print(f"[{domain.name}] before: held-out raw {100 * before:.0f}%", flush=True)
    rows = [{"name": "trained (before)", "iterations": 0, "paths": 0, "points": 0,
             "held_out_raw_success": before, "seconds": run.seconds["train"]}]
    learns = {}
    for label in args.labels:
        learn = learns[label] = learn_one_by_one(run, starts, queries, args, label)
        success = held_out(learn["field"], queries)
        rows.append({"name": f"learn {LABELS[label]}: {learn['outcomes']['learned']} repairs "
                             f"one by one, {args.learn_iterations} it. each",
                     "iterations": learn["iterations"], "paths": learn["outcomes"]["learned"],
                     "points": learn["points"], "held_out_raw_success": success,
                     "seconds": learn["seconds"]})
        print(f"[{domain.name}] learn ({label}): held-out raw {100 * success:.0f}%",
              flush=True)
    learn = learns[args.labels[0]]
    if learn["iterations"]:  # the control: as many iterations, no new data
        t0 = time.perf_counter()
        field, _ = fine_tune(run.field, run.training_domain, run.data.dataset,
                             run.field.config, learn["iterations"], progress=False)
        success = held_out(field, queries)
        print(f"[{domain.name}] trained on, no new data: held-out raw {100 * success:.0f}%",
              flush=True)
        rows.append({"name": "trained on without new data, the same iterations",
                     "iterations": learn["iterations"], "paths": 0, "points": 0,
                     "held_out_raw_success": success, "seconds": time.perf_counter() - t0})
    budgets = []
    if learn["iterations"]:
        budgets.append(("refine: 1 round of the same starts, the same iterations",
                        RefineConfig(rounds=1, starts=args.starts,
                                     iterations=learn["iterations"], seed=args.seed)))
    if args.refine_default:
        budgets.append(("refine DIR defaults: 3 rounds x 100 starts x 1000 it.",
                        RefineConfig(seed=args.seed)))
    refines = []
    for name, rc in budgets:
        field, info = refined(run, rc)
        success = held_out(field, queries)
        print(f"[{domain.name}] {name}: held-out raw {100 * success:.0f}%", flush=True)
        rows.append({"name": name, "iterations": info["iterations"],
                     "paths": sum(r["paths"] for r in info["rounds"]), "points": info["points"],
                     "held_out_raw_success": success, "seconds": info["seconds"]})
        refines.append({"name": name, "config": asdict(rc), **info})
    result = {"robot": domain.name, "seed": args.seed, "queries": args.queries,
              "starts": args.starts, "rows": rows, "command": command,
              "learn": {label: {k: v for k, v in r.items() if k != "field"}
                        for label, r in learns.items()}, "refine": refines,
              "train_seconds": run.seconds}
    result = stamped(result, {"data": config, "train": train, "args": vars(args)})
    write_json(out / f"{domain.name}.json", result)
    text = markdown(domain.name, result, command)
    write_atomic(out / f"{domain.name}.md", lambda tmp: tmp.write_text(text))
    print(text)


if __name__ == "__main__":
    main()
