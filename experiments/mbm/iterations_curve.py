"""Raw success against training iterations on MotionBenchMaker problems (issue 42, item 2): does
a check that needs no OMPL, the raw success of descents from fresh random starts (a validation
set), track the raw success on held-out starts, so that training could stop when it stops
rising instead of at the 10 000-iteration cap?

Per problem: import, train with ``train``'s defaults (the fit rule, the goal graph; banks and
data from the cache of the benchmark's runs, WORK/cache), the training state kept every
``--every`` iterations; at each kept state and for the final field (after the fit rule's
restores), the raw certified success of
- **test**: the benchmark's queries (the request and its 10 random starts, the same seed stream
  as experiments/mbm/benchmark.toml) and ``--test`` more random starts;
- **validation**: ``--validation`` random starts of a stream of their own;
- **self**: the starts of the field's own data paths.
Writes OUT/PROBLEM.json per problem and OUT/summary.{md,json} over every problem in OUT.

Run (the committed table; seed 0, problems 1 and 3 of each scenario):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/mbm/iterations_curve.py --problems 0001 0003
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import threading
import time
from pathlib import Path

import numpy as np
import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.parallel import run_parallel
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.problem_queries import (
    QueryConfig,
    data_config,
    import_problem,
    query_starts,
)
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.robot.moveit_import import find_problems
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG, default_convergence, train_robot

ROOT = Path(__file__).resolve().parents[2]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--problems", nargs="+", default=["0001", "0003"],
                   help="problem numbers of each scenario (default: the two choosing ones)")
    p.add_argument("--folder", type=Path, default=ROOT / "benchmarks" / "mbm" / "panda")
    p.add_argument("--every", type=int, default=1000, help="iterations between kept states")
    p.add_argument("--test", type=int, default=40, help="more held-out random starts")
    p.add_argument("--validation", type=int, default=50, help="validation random starts")
    p.add_argument("--iterations", type=int, default=None,
                   help="fixed training iterations instead of train's rule (smoke runs)")
    p.add_argument("--workers", type=int, default=2, help="problems at once (one core each)")
    p.add_argument("--work", type=Path, default=ROOT / "runs" / "mbm")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "mbm" /
                   "iterations")
    p.add_argument("--summary-only", action="store_true", help="tabulate OUT's rows")
    args = p.parse_args(argv)
    if args.every < 1 or args.test < 0 or args.validation < 1:
        p.error("--every and --validation must be >= 1, --test >= 0")
    return args


def keep_states(source: Path, kept: Path, stop: threading.Event) -> None:
    """Copy every training state the checkpointer writes to ``source`` (it keeps only the
    last) into ``kept``, until ``stop``."""
    kept.mkdir(parents=True, exist_ok=True)
    while not stop.is_set():
        for f in source.glob("state-*.pt"):
            if not (kept / f.name).is_file():
                with contextlib.suppress(FileNotFoundError):  # replaced before it was opened
                    shutil.copyfile(f, kept / f.name)
        stop.wait(0.2)


def success(field, starts: np.ndarray) -> float:
    return float(np.mean([r.success for r in NeuralPlanner(field).plan_batch(starts)]))


def measure(task: tuple) -> dict:
    """Train one problem, keeping its states; the raw success of each kept state."""
    problem, args = task
    work = args.work / problem["name"]
    toml, message = import_problem(QueryConfig(), problem, work)
    if toml is None:
        return {"problem": problem["name"], "status": message}
    domain = CSpaceDomain.from_toml(toml)
    data = data_config(QueryConfig(), domain)
    train = ROBOT_TRAIN_CONFIG.replace(seed=0, convergence=default_convergence(data),
                                       checkpoint_every=args.every, max_iterations=10_000,
                                       select_every=0)  # the curve of the committed table
    if args.iterations is not None:
        train = train.replace(min_iterations=args.iterations, max_iterations=args.iterations)
    ckpt, kept = work / "curve-checkpoint", work / "curve-states"
    for d in (ckpt, kept):
        shutil.rmtree(d, ignore_errors=True)
    stop = threading.Event()
    watcher = threading.Thread(target=keep_states, args=(ckpt, kept, stop), daemon=True)
    watcher.start()
    t0 = time.perf_counter()
    run = train_robot(domain, data, train, cache_dir=args.work / "cache", progress=False,
                      checkpoint_dir=ckpt)
    seconds = time.perf_counter() - t0
    stop.set()
    watcher.join()
    test = query_starts(domain, 10, 0, args.test)
    validation = domain.sample_interior(args.validation,
                                        np.random.default_rng(np.random.SeedSequence([0, 16])))
    own = np.array([p[0] for p in run.data.paths[:10]])
    field = run.field
    final_state = {k: v.clone() for k, v in field.model.state_dict().items()}
    points = []
    for f in sorted(kept.glob("state-*.pt")):
        field.model.load_state_dict(torch.load(f, weights_only=True)["model"])
        points.append({"iteration": int(f.stem.split("-")[1]), "test": success(field, test),
                       "validation": success(field, validation), "self": success(field, own)})
    field.model.load_state_dict(final_state)
    points.append({"iteration": run.result.iterations, "final": True,
                   "test": success(field, test), "validation": success(field, validation),
                   "self": success(field, own)})
    shutil.rmtree(kept, ignore_errors=True)
    return {"problem": problem["name"], "scenario": problem["scenario"], "status": "ok",
            "points": points, "train_seconds": run.seconds.get("train"),
            "seconds": seconds, "test_starts": len(test), "validation_starts": len(validation)}


def summary(rows: list[dict]) -> tuple[dict, str]:
    """Mean raw success per kept iteration over the problems, the correlation of validation
    with test, what stopping at the validation's first non-rising check would give, and what keeping
    the state with the best validation success would."""
    ok = [r for r in rows if r["status"] == "ok"]
    its = sorted({p["iteration"] for r in ok for p in r["points"] if not p.get("final")})
    table = []
    for it in its:
        at = [next(p for p in r["points"] if p["iteration"] == it and not p.get("final"))
              for r in ok if any(p["iteration"] == it and not p.get("final")
                                 for p in r["points"])]
        table.append({"iteration": it, "problems": len(at),
                      **{k: float(np.mean([p[k] for p in at])) for k in ("test", "validation",
                                                                          "self")}})
    final = [next(p for p in r["points"] if p.get("final")) for r in ok]
    pairs = [(p["validation"], p["test"]) for r in ok for p in r["points"]]
    corr = float(np.corrcoef(np.array(pairs).T)[0, 1]) if len(pairs) > 2 else None
    stopped = []
    for r in ok:  # stop at the first check whose validation success does not rise
        kept = [p for p in r["points"] if not p.get("final")]
        stop = next((b for a, b in zip(kept, kept[1:], strict=False)
                     if b["validation"] <= a["validation"]), kept[-1])
        stopped.append(stop)
    best = [max(r["points"], key=lambda p: (p["validation"], p["iteration"])) for r in ok]
    patience = [patience_stop(ok, k) for k in PATIENCE]
    result = {"problems": len(ok), "per_iteration": table, "patience": patience,
              "best_validation_state": {  # keep the state whose validation descents did best
                  "iterations": float(np.median([p["iteration"] for p in best])),
                  "test": float(np.mean([p["test"] for p in best]))},
              "final": {k: float(np.mean([p[k] for p in final])) for k in
                        ("test", "validation", "self")},
              "validation_test_correlation": corr,
              "stop_when_validation_stops_rising": {
                  "iterations": float(np.median([p["iteration"] for p in stopped])),
                  "test": float(np.mean([p["test"] for p in stopped]))}}
    lines = ["| iteration | problems | test raw | validation raw | self (data starts) |",
             "|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| {t['iteration']} | {t['problems']} | {100 * t['test']:.1f}% | "
                     f"{100 * t['validation']:.1f}% | {100 * t['self']:.1f}% |")
    f = result["final"]
    lines.append(f"| final (fit rule) | {len(ok)} | {100 * f['test']:.1f}% | "
                 f"{100 * f['validation']:.1f}% | {100 * f['self']:.1f}% |")
    s = result["stop_when_validation_stops_rising"]
    text = ("\n".join(lines) + f"\n\nValidation against test, all kept states of all problems: "
            f"correlation {corr:.2f}. Stopping each problem at its first check whose "
            f"validation success does not rise: median {s['iterations']:.0f} iterations, test "
            f"raw {100 * s['test']:.1f}%. Keeping each problem's state (kept or final) whose "
            f"validation success is highest: median "
            f"{result['best_validation_state']['iterations']:.0f} iterations, test raw "
            f"{100 * result['best_validation_state']['test']:.1f}%.\n")
    lines = ["", "Early stopping on the validation descents, as the descent selection would "
             "run it (training/descent_selection.py: the state with the best validation success "
             "so far is kept, the later of ties), stopping after `patience` checks without a "
             "new best:", "",
             "| patience (checks) | median stop | latest stop | test raw of the kept state |",
             "|---|---|---|---|"]
    for row in patience:
        label = row["patience"] or "none (the last kept state)"
        lines.append(f"| {label} | {row['median_stop']:.0f} | {row['latest_stop']:.0f} | "
                     f"{100 * row['test']:.1f}% |")
    return result, text + "\n".join(lines) + "\n"


PATIENCE = (1, 2, 3, 4, 0)
"""The patience values ``summary`` tabulates (0: no stop before the last kept state)."""


def patience_stop(rows: list[dict], patience: int) -> dict:
    """Stop each problem after ``patience`` kept states (0: never) without a new best
    validation success, keeping the best so far (the later of ties): the median and latest
    stopping iteration and the mean test raw success of the kept states."""
    stops, tests = [], []
    for r in rows:
        kept = [p for p in r["points"] if not p.get("final")]
        best, since = kept[0], 0
        stop = kept[-1]
        for p in kept:
            if p["validation"] >= best["validation"]:
                best, since = p, 0
            else:
                since += 1
            if patience and since >= patience:
                stop = p
                break
        stops.append(stop["iteration"])
        tests.append(best["test"])
    return {"patience": patience, "median_stop": float(np.median(stops)),
            "latest_stop": float(max(stops)), "test": float(np.mean(tests))}


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    capture()
    torch.set_num_threads(1)
    command = rerun_command(__file__, argv)
    args.out.mkdir(parents=True, exist_ok=True)
    problems = [p for p in find_problems(args.folder, None, None)
                if any(p["name"].endswith(n[-4:]) for n in args.problems)]
    todo = [p for p in problems if not (args.out / f"{p['name']}.json").is_file()]
    if not args.summary_only:
        for outcome in run_parallel(measure, [(p, args) for p in todo], args.workers):
            if not outcome.ok:
                print(f"{outcome.task[0]['name']}: failed\n{outcome.error}", flush=True)
                continue
            row = stamped({**outcome.value, "command": command},
                          {"every": args.every, "test": args.test,
                           "validation": args.validation})
            write_json(args.out / f"{row['problem']}.json", row)
            print(f"{row['problem']}: " + ", ".join(
                f"{p['iteration']}: {100 * p['test']:.0f}/{100 * p['validation']:.0f}"
                for p in row.get("points", [])), flush=True)
    rows = [json.loads(f.read_text()) for f in sorted(args.out.glob("*.json"))
            if f.name != "summary.json"]
    result, text = summary(rows)
    made = list(dict.fromkeys(r["command"] for r in rows if "command" in r)) or [command]
    text = (f"# Raw success against training iterations ({result['problems']} MBM problems)\n\n"
            f"Re-run (the rows came from): `{'`, `'.join(made)}`\n\n"
            f"Mean raw certified success over the problems: test = the "
            f"benchmark's 11 queries and {args.test} more random starts, validation = "
            f"{args.validation} random starts of another stream, self = the data paths' "
            f"starts.\n\n" + text)
    write_json(args.out / "summary.json", stamped({**result, "command": command,
                                                   "sources": [str(f) for f in
                                                               sorted(args.out.glob("*-*.json"))]},
                                                  {"every": args.every}))
    write_atomic(args.out / "summary.md", lambda tmp: tmp.write_text(text))
    print(text)


if __name__ == "__main__":
    main()
