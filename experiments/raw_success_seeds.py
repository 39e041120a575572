"""Raw success over seeds (issue 28): one lever of experiments/raw_success.py trained with
seeds 0..9 under the paper's stopping rule and under the fit rule, on the same held-out queries.

Run (the committed table; planar2, the shell-paths lever, 10 seeds, both rules):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/raw_success_seeds.py robots/planar2.toml \
        --workers 2

Each (seed, rule) is one ``raw_success.py ROBOT --levers LEVER --train-seed S --convergence
RULE --no-hybrid --out OUT/RULE`` run (its own process; a row already there with the same
configuration is kept, so an interrupted sweep goes on where it stopped). A seed draws the
banks, the data paths and the weights; the 100 held-out queries are seed 0's for every row.
The OMPL reference lengths of those queries are computed once, by the first run, and shared by
both rules' folders. Writes OUT/seeds.{md,json} and OUT/seeds.png (default OUT:
experiments/results/raw_success_seeds/ROBOT).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import stamped

HERE = Path(__file__).parent
RULES = ("paper", "fit")
TARGET = 0.95
"""planar2's raw-success target (issue 15), the line in the figure."""


def row_file(out: Path, rule: str, lever: str, seed: int) -> Path:
    """Where raw_success.py writes the row of ``seed`` (seed 0 is the queries' seed)."""
    return out / rule / (f"{lever}.json" if seed == 0 else f"{lever}@seed{seed}.json")


def run_one(robot: Path, lever: str, rule: str, seed: int, out: Path, extra: list[str]) -> int:
    """One raw_success.py run; its exit status."""
    cmd = [sys.executable, str(HERE / "raw_success.py"), str(robot), "--levers", lever,
           "--train-seed", str(seed), "--convergence", rule, "--no-hybrid",
           "--out", str(out / rule), *extra]
    return subprocess.run(cmd, stdout=subprocess.DEVNULL, check=False).returncode


def share_reference(out: Path) -> None:
    """Copy the OMPL reference of the queries into every rule's folder that lacks it
    (raw_success.py recomputes it where its starts differ)."""
    found = [out / r / "ompl_reference.json" for r in RULES
             if (out / r / "ompl_reference.json").is_file()]
    for rule in RULES:
        target = out / rule / "ompl_reference.json"
        if found and not target.is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(found[0], target)


def summary(out: Path, lever: str, seeds: list[int]) -> dict:
    """Per rule: the raw success of every seed whose row exists, and its spread."""
    result: dict = {"lever": lever, "rules": {}}
    for rule in RULES:
        rows = {s: json.loads(row_file(out, rule, lever, s).read_text()) for s in seeds
                if row_file(out, rule, lever, s).is_file()}
        raw = [rows[s]["raw_success"] for s in sorted(rows)]
        result["rules"][rule] = {
            "seeds": sorted(rows), "raw_success": raw,
            "self_consistency": [rows[s]["self_consistency"] for s in sorted(rows)],
            "train_minutes": [rows[s]["seconds"]["train"] / 60 for s in sorted(rows)],
            "median": float(np.median(raw)) if raw else None,
            "worst": float(min(raw)) if raw else None,
            "at_target": int(sum(r >= TARGET for r in raw)),
        }
    return result


def markdown(robot: str, result: dict, command: str) -> str:
    lines = [f"# {robot}: raw certified success over seeds, the paper's rule against the fit "
             f"rule (lever {result['lever']})", "", f"Re-run: `{command}`", "",
             "| rule | seeds | raw success per seed (%) | median | worst | seeds ≥ 95 % | "
             "train min (median) |", "|---|---|---|---|---|---|---|"]
    for rule, r in result["rules"].items():
        if not r["seeds"]:
            continue
        per_seed = " / ".join(f"{100 * v:.0f}" for v in r["raw_success"])
        lines.append(f"| {rule} | {len(r['seeds'])} | {per_seed} | {100 * r['median']:.0f}% | "
                     f"{100 * r['worst']:.0f}% | {r['at_target']} | "
                     f"{np.median(r['train_minutes']):.1f} |")
    return "\n".join(lines) + "\n"


def figure(path: Path, robot: str, result: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    for k, (rule, r) in enumerate(result["rules"].items()):
        jitter = np.linspace(-0.12, 0.12, max(len(r["seeds"]), 1))[:len(r["seeds"])]
        ax.scatter(k + jitter, [100 * v for v in r["raw_success"]], s=18, label=rule)
    ax.axhline(100 * TARGET, color="k", lw=0.8, ls="--")
    ax.set_xticks(range(len(RULES)), [f"{r} rule" for r in RULES])
    ax.set_ylabel("raw certified success (%)")
    ax.set_ylim(0, 102)
    ax.set_title(f"{robot}: one dot per seed ({result['lever']})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("robot", type=Path, help="robot config, e.g. robots/planar2.toml")
    p.add_argument("--lever", default="shell", help="raw_success.py lever (default shell)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    p.add_argument("--workers", type=int, default=1, help="seeds trained at once")
    p.add_argument("--out", type=Path, default=None,
                   help="results folder (default experiments/results/raw_success_seeds/ROBOT)")
    p.add_argument("--summary-only", action="store_true", help="tabulate the rows there")
    args, extra = p.parse_known_args(argv)
    if not args.robot.is_file():
        p.error(f"robot config {args.robot}: no such file")
    if args.workers < 1:
        p.error(f"--workers {args.workers}: expected at least 1")
    out = args.out or HERE / "results" / "raw_success_seeds" / args.robot.stem
    if not args.summary_only:
        from tqdm.auto import tqdm

        # rule-major: the runs at once are of different seeds, and a seed's second rule
        # finds its banks and data paths cached by its first
        todo = [(s, rule) for rule in RULES for s in args.seeds
                if not row_file(out, rule, args.lever, s).is_file()]
        share_reference(out)
        done = 0
        if todo and not (out / todo[0][1] / "ompl_reference.json").is_file():
            s, rule = todo.pop(0)  # alone: it computes the queries' OMPL reference
            if run_one(args.robot, args.lever, rule, s, out, extra):
                sys.exit(f"raw_success.py failed on seed {s}, rule {rule}")
            share_reference(out)
            done = 1
        with ThreadPoolExecutor(args.workers) as pool, tqdm(total=len(todo) + done,
                                                           initial=done, desc="seeds") as bar:
            jobs = {pool.submit(run_one, args.robot, args.lever, rule, s, out, extra): (s, rule)
                    for s, rule in todo}
            for job, (s, rule) in jobs.items():
                if job.result():
                    print(f"seed {s}, rule {rule}: raw_success.py failed", flush=True)
                bar.update()
    result = summary(out, args.lever, args.seeds)
    command = ("OMP_NUM_THREADS=1 .venv/bin/python experiments/raw_success_seeds.py "
               f"{args.robot} --lever {args.lever} --seeds {' '.join(map(str, args.seeds))}"
               + (f" {' '.join(extra)}" if extra else ""))
    write_json(out / "seeds.json", stamped({**result, "command": command},
                                           {"robot": args.robot.stem, "seeds": args.seeds}))
    text = markdown(args.robot.stem, result, command)
    write_atomic(out / "seeds.md", lambda tmp: tmp.write_text(text))
    figure(out / "seeds.png", args.robot.stem, result)
    print(text)


if __name__ == "__main__":
    main()
