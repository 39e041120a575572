"""What the MotionBenchMaker development scripts share (warm_start.py, clearance_cost.py,
refine_repair.py): their command-line options and the problems they train on."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, rerun_command, stamped
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.problem_queries import QueryConfig, data_config, import_problem
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.robot.moveit_import import find_problems
from cspace_geodesic.training.robot import (
    ROBOT_TRAIN_CONFIG,
    RobotDataConfig,
    default_convergence,
)

ROOT = Path(__file__).resolve().parents[2]


def add_output_args(p: argparse.ArgumentParser, out: str, threads: int) -> None:
    """--test, --threads, --work, --out (experiments/results/mbm/OUT) and --summary-only."""
    p.add_argument("--test", type=int, default=40, help="more held-out random starts")
    p.add_argument("--threads", type=int, default=threads, help="torch threads")
    p.add_argument("--work", type=Path, default=ROOT / "runs" / "mbm")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "mbm" / out)
    p.add_argument("--summary-only", action="store_true", help="tabulate OUT's rows")


def add_training_args(p: argparse.ArgumentParser) -> None:
    """--scenarios, --number, --folder, --every and --cap: problem 1 of four scenarios (the
    development row), trained with the descent selection's checks to a cap."""
    p.add_argument("--scenarios", nargs="+",
                   default=["box", "bookshelf_small", "table_pick", "cage"])
    p.add_argument("--number", default="0001", help="problem number of each scenario")
    p.add_argument("--folder", type=Path, default=ROOT / "benchmarks" / "mbm" / "panda")
    p.add_argument("--every", type=int, default=500, help="iterations between the checks")
    p.add_argument("--cap", type=int, default=6000, help="training iterations of each arm")


def check_training_args(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """The parser's error unless the checks, the cap, the test starts and threads make sense."""
    if args.every < 1 or args.cap < args.every or args.test < 0 or args.threads < 1:
        p.error("--every >= 1, --cap >= --every, --test >= 0 and --threads >= 1 expected")


def dev_problems(args: argparse.Namespace) -> list[dict]:
    """The problems of ``--scenarios`` numbered ``--number`` under ``--folder``."""
    return [p for p in find_problems(args.folder, args.scenarios, None)
            if p["name"].endswith(args.number[-4:])]


def begin(args: argparse.Namespace, script: str, argv: list[str] | None) -> str:
    """A script's start: provenance captured, ``--threads`` torch threads, ``--out`` made; the
    command that re-runs it."""
    capture()
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    return rerun_command(script, argv)


def setup(problem: dict, args: argparse.Namespace, seed: int = 0
          ) -> tuple[CSpaceDomain, RobotDataConfig, TrainConfig] | str:
    """A problem imported into WORK/PROBLEM with ``train``'s default data and training (the
    descent selection every ``--every`` to ``--cap``) for ``seed``; the importer's message
    where the request does not import."""
    toml, message = import_problem(QueryConfig(), problem, args.work / problem["name"])
    if toml is None:
        return message
    domain = CSpaceDomain.from_toml(toml)
    data = data_config(QueryConfig(seed=seed), domain)
    train = ROBOT_TRAIN_CONFIG.replace(seed=seed, convergence=default_convergence(data),
                                       select_every=args.every, max_iterations=args.cap)
    return domain, data, train


def read_rows(out: Path, pattern: str) -> list[dict]:
    """The rows (JSON) in ``out`` whose names match ``pattern``, in name order."""
    return [json.loads(f.read_text()) for f in sorted(out.glob(pattern))]


def write_summary(out: Path, command: str, rows: list[dict], title: str, note: str,
                  result: dict, table: str, config: dict) -> None:
    """OUT/summary.md (``title``, the commands the rows came from, ``note``, ``table``) and
    OUT/summary.json (``result``, stamped with ``config``); the markdown is printed."""
    made = list(dict.fromkeys(r["command"] for r in rows if "command" in r)) or [command]
    text = (f"# {title}\n\nRe-run (the rows came from): `{'`, `'.join(made)}`\n\n{note}\n\n"
            + table)
    write_json(out / "summary.json", stamped({**result, "command": command}, config))
    write_atomic(out / "summary.md", lambda tmp: tmp.write_text(text))
    print(text)
