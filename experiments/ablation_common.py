"""Shared pieces of the ablation scripts: command-line options, tables in the paper's layout."""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.provenance import capture, stamped
from cspace_geodesic.evaluation.ablation import (
    Trial,
    load_record,
    run_sweep,
    statistics,
    trial_path,
)

HERE = Path(__file__).parent
RESULTS = HERE / "results"
PAPER = json.loads((HERE / "paper_tables.json").read_text())
SEEDS = list(range(12))


def sweep_parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--workers", type=int, default=2, help="parallel trials (process pool)")
    p.add_argument("--ray", default=None, metavar="local|auto|ADDRESS",
                   help="run trials with Ray: 'local' starts one with --workers CPUs, 'auto' or "
                        "an address joins a cluster (pip install '.[cluster]')")
    p.add_argument("--variant", choices=["faithful", "improved"], default="faithful")
    p.add_argument("--smoke", action="store_true", help="2 trials, 20 iterations (for tests)")
    p.add_argument("--out", type=Path, default=None, help="results folder (default "
                   "experiments/results, or experiments/results/smoke with --smoke)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--report-only", action="store_true",
                   help="tabulate the trials already finished; run nothing")
    return p


def smoke_trial(trial: Trial) -> Trial:
    """The same trial, cut to 20 iterations."""
    return Trial(trial.domain, trial.data_size, trial.noise, trial.seed, trial.variant,
                 max_iterations=20, min_iterations=20)


def run(args: argparse.Namespace, trials: list[Trial]) -> tuple[list[dict[str, Any]], Path, float]:
    """Run the sweep as the options say; (records, results folder, seconds)."""
    out = args.out or (RESULTS / "smoke" if args.smoke else RESULTS)
    if args.report_only:
        trials = [t for t in trials if load_record(trial_path(out, t)) is not None]
    capture()
    start = time.perf_counter()
    records = run_sweep(trials, out, workers=args.workers, ray_address=args.ray,
                        progress=not args.quiet)
    return records, out, time.perf_counter() - start


def cell(stats: dict[str, float], digits: int = 3) -> str:
    """'mean ± std<br>(min, max)', the paper's two-row layout in one markdown cell."""
    if stats["n"] == 0:
        return "—"
    f = f"{{:.{digits}g}}"
    return (f"{f.format(stats['mean'])} ± {f.format(stats['std'])}<br>"
            f"({f.format(stats['min'])}, {f.format(stats['max'])})")


def paper_cell(values: list[float] | None) -> str:
    if values is None:
        return "—"
    mean, std, lo, hi = values
    return f"{mean:g} ± {std:g}<br>({lo:g}, {hi:g})"


def metric_stats(records: list[dict[str, Any]], metric: str) -> dict[str, float]:
    return statistics(r["metrics"][metric] for r in records if r["status"] == "ok")


def machine() -> dict[str, Any]:
    return {"cpu": platform.processor() or platform.machine(), "cores": _cores(),
            "torch": torch.__version__, "threads_per_trial": 1, "python":
            platform.python_version()}


def _cores() -> int:
    import os

    return os.cpu_count() or 0


def write_text(path: Path, text: str) -> None:
    write_atomic(path, lambda tmp: tmp.write_text(text))


def write_summary(path: Path, summary: dict[str, Any], config: Any = None) -> None:
    """Write a sweep's summary JSON with its provenance (``config``: the script's arguments)."""
    write_json(path, stamped(summary, config))
