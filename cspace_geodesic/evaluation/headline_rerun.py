"""Re-run the headline tables (README.md, docs/results.md: robots against OMPL, raw success,
MotionBenchMaker) at the checked-out code, on two cores, resuming where an earlier call stopped.

Run: .venv/bin/cspace-geodesic results rerun [--workers 2] [--only NAME ...] [--list]

Each job is one command the README writes next to its table (the MotionBenchMaker sweep split
by scenario); the jobs run longest first on ``--workers`` processes, each with
``OMP_NUM_THREADS=1``, logs in runs/headline/NAME.log. A job is skipped while every result it
writes is there (MotionBenchMaker: a row per problem of its scenario, so a run cut off part
way resumes) and current (evaluation/results_check.py's rule); otherwise its results that are
not current are removed first (the scripts keep a row whose configuration is unchanged,
whatever code made it) and the command runs. The data caches (banks, OMPL paths) are a fresh
folder per commit, runs/headline/cache-COMMIT, so no data made by earlier code is reused. At
the end the MotionBenchMaker summary is written over every problem row and ``cspace-geodesic
results check --headline`` says what is still not current. The tree must be clean (a result
made on uncommitted code is stale by the rule). About 3 h of both cores in all (the minutes
per job below are those of the last re-run; the MotionBenchMaker problems are the shipped
benchmarks/mbm/panda).
"""

from __future__ import annotations

import argparse
import functools
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from cspace_geodesic.evaluation import results_check

ROOT = results_check.ROOT
RESULTS = "experiments/results"
MBM_SCENARIOS = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage",
                 "table_pick", "table_under_pick")
MBM_PROBLEMS = "benchmarks/mbm/panda"
"""The MotionBenchMaker problems shipped with the repository (benchmarks/mbm/README.md)."""
CLI = ".venv/bin/cspace-geodesic"
MBM = [CLI, "study", "experiments/mbm/benchmark.toml"]
RAW_SETTINGS = ["--set", "levers=['region+shell+graph']", "--set", "no_hybrid=true",
                "--set", "settings.path_planner=roadmap", "--set", "settings.shell_planner=roadmap",
                "--set", "settings.path_budget=2.0", "--set", "settings.convergence=fit",
                "--set", "settings.iterations=10000"]
"""The levers study of the headline raw rows (region+shell+graph, the fit rule, 10 000
iterations, roadmap data; the panda's and UR5's study files otherwise plan RRTConnect data)."""


@dataclass(frozen=True)
class Job:
    name: str
    minutes: float
    """Expected minutes on one core (the order: longest first)."""
    command: list[str]
    """The command line (``.venv/bin/...`` from the checkout's root)."""
    results: tuple[str, ...]
    """Globs (from the checkout's root) of the results it writes."""
    expected: Callable[[], list[str]] | None = None
    """The files it must leave (MotionBenchMaker: one row per problem), when known."""


def _mbm_rows(scenario: str) -> list[str]:
    """The rows the MotionBenchMaker job of ``scenario`` writes: one per problem shipped in
    benchmarks/mbm/panda."""
    from cspace_geodesic.robot.moveit_import import find_problems

    return [f"{RESULTS}/mbm/problems/{p['name']}.json"
            for p in find_problems(ROOT / MBM_PROBLEMS, [scenario], None)]


def _compare(robot: str, minutes: float) -> Job:
    return Job(f"compare-{robot}", minutes,
               [CLI, "study", f"experiments/robots/pipeline_{robot}.toml"],
               (f"{RESULTS}/{robot}/compare.json", f"{RESULTS}/{robot}/compare.md"))


def _raw(robot: str, seed: int, minutes: float) -> Job:
    out = f"{RESULTS}/raw_success/{robot}/goal-graph-fit-10000"
    row = "region+shell+graph" + ("" if seed == 0 else f"@seed{seed}")
    return Job(f"raw-{robot}-seed{seed}", minutes,
               [CLI, "study", f"experiments/robots/levers_{robot}.toml", *RAW_SETTINGS,
                "--set", f"train_seeds=[{seed}]", "--out", out], (f"{out}/{row}.json",))


JOBS: tuple[Job, ...] = (
    *(Job(f"mbm-{s}", 35.0, [*MBM, "--set", f"scenarios=['{s}']"],
          (f"{RESULTS}/mbm/problems/{s}-*.json",), functools.partial(_mbm_rows, s))
      for s in MBM_SCENARIOS),
    _compare("ur5", 23.0),
    _compare("panda", 17.0),
    _compare("planar2", 12.0),
    _raw("panda", 0, 19.0),
    _raw("panda", 1, 19.0),
    _raw("ur5", 0, 15.0),
    Job("raw-planar2-seed0", 5.0, [CLI, "study", "experiments/robots/levers_planar2.toml",
                                   "--set", "levers=['shell']"],
        (f"{RESULTS}/raw_success/planar2/shell.json",)),
)
"""The README's headline commands (its headline marks name the results)."""
MBM_SUMMARY = (f"{RESULTS}/mbm/summary.md", f"{RESULTS}/mbm/summary.json")
"""Written at the end, over every scenario's rows (a job writes the summary of what exists)."""


def _files(job: Job) -> list[str]:
    return sorted(str(p.relative_to(ROOT)) for g in job.results for p in ROOT.glob(g))


def missing(job: Job) -> list[str]:
    """The files the job must leave that are not there (a run cut off part way)."""
    present = set(_files(job))
    return [f for f in (job.expected() if job.expected else []) if f not in present]


def not_current(job: Job) -> list[str] | None:
    """The job's results that are not current (None: it has none yet, so it must run)."""
    files = _files(job)
    if not files:
        return None
    results_check.reset(ROOT)
    return [f for f in files if results_check.judge(f, set()).status != "current"]


def state(job: Job, stale: list[str] | None, gone: list[str]) -> str:
    """``current`` when every result it writes is there and current, else why not
    (``stale``, ``gone``: its ``not_current`` and ``missing``)."""
    if stale is None:
        return "no results yet"
    return ", ".join([f"{len(stale)} not current"] * bool(stale)
                     + [f"{len(gone)} missing"] * bool(gone)) or "current"


def run(job: Job, cache: Path, logs: Path) -> str:
    """One job: skipped when current, else its stale results removed and its command run."""
    stale = not_current(job)
    if state(job, stale, missing(job)) == "current":
        return f"{job.name}: current, skipped"
    for f in stale or []:
        (ROOT / f).unlink()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "CSPACE_GEODESIC_CACHE": str(cache)}
    start = time.monotonic()
    with open(logs / f"{job.name}.log", "w") as log:
        rc = subprocess.run(job.command, cwd=ROOT, env=env, stdout=log,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL).returncode
    minutes = (time.monotonic() - start) / 60
    return (f"{job.name}: {'done' if rc == 0 else f'FAILED (exit {rc})'} in {minutes:.0f} min"
            f" (log {logs / job.name}.log)")


def dirty_code() -> list[str]:
    """Uncommitted changes to what the jobs run (the package, the study files and scripts, the
    robots); the results an earlier, cut-off call wrote do not count."""
    out = subprocess.run(["git", "status", "--porcelain", "--", "cspace_geodesic", "viz",
                          "experiments", ":!experiments/results", "robots"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return [line[3:] for line in out.splitlines()]


def build_parser() -> argparse.ArgumentParser:
    """The options of ``cspace-geodesic results rerun``."""
    p = argparse.ArgumentParser(prog="cspace-geodesic results rerun",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--workers", type=int, default=2, help="jobs at once (one core each)")
    p.add_argument("--only", nargs="+", default=None, choices=[j.name for j in JOBS],
                   help="only these jobs")
    p.add_argument("--list", action="store_true", help="list the jobs and their state")
    return p


def main(argv: list[str] | None = None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    if args.workers < 1:
        p.error(f"--workers {args.workers}: expected at least 1")
    jobs = sorted((j for j in JOBS if args.only is None or j.name in args.only),
                  key=lambda j: -j.minutes)
    if args.list:
        for j in jobs:
            now = state(j, not_current(j), missing(j))
            print(f"{j.name:24s} ~{j.minutes:3.0f} min  {now}:  {shlex.join(j.command)}")
        return 0
    dirty = dirty_code()
    if dirty:
        p.error(f"uncommitted changes to {', '.join(dirty[:4])}: commit them first (a result "
                "made on uncommitted code is stale)")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.strip()
    logs = ROOT / "runs" / "headline"
    cache = logs / f"cache-{commit}"
    cache.mkdir(parents=True, exist_ok=True)
    print(f"{len(jobs)} jobs on {args.workers} workers at {commit}; logs in {logs}", flush=True)
    with ThreadPoolExecutor(args.workers) as pool:
        for done in as_completed([pool.submit(run, j, cache, logs) for j in jobs]):
            print(done.result(), flush=True)
    if any(j.name.startswith("mbm-") for j in jobs):  # the summary over every scenario's rows
        subprocess.run([*MBM, "--set", "summary_only=true"], cwd=ROOT, check=False,
                       env={**os.environ, "OMP_NUM_THREADS": "1"})
    return subprocess.run([CLI, "results", "check",
                           "--headline"], cwd=ROOT,
                          check=False).returncode


if __name__ == "__main__":
    sys.exit(main())
