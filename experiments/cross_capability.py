"""How far the 2D paper reproduction moves when torch's CPU kernels change (issue 39).

torch picks its CPU kernels by instruction set (DEFAULT, AVX2, AVX512, ...; the environment
variable ``ATEN_CPU_CAPABILITY`` holds it to a lower one). Their float rounding differs, and the
paper's stopping rule (>= 1000 iterations, then stop when the 100-iteration mean loss moves
by < 1e-4) turns a rounding difference into hundreds of iterations. This script re-runs the
non-convex 10- and 100-point rows of the data-quantity ablation (seeds 0-11, the faithful
variant, today's trainer) once per capability, each in a process of its own holding that
capability, and tabulates per row and capability the e_distance mean ± std, the iterations,
and the per-seed differences between capabilities, beside the committed table's row.

Re-run (about 15 min on 2 cores for the three; resumes from
experiments/results/cross_capability/CAP/):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/cross_capability.py \
        --capabilities avx512 avx2 default --workers 2
Writes experiments/results/cross_capability.{md,json}.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
from ablation_common import write_text

from cspace_geodesic.core.atomic_io import write_json
from cspace_geodesic.core.provenance import capture, stamped
from cspace_geodesic.evaluation.ablation import Trial, load_record, run_sweep, statistics

HERE = Path(__file__).parent
OUT = HERE / "results" / "cross_capability"
SIZES = (10, 100)
SEEDS = tuple(range(12))
CAPABILITIES = ("default", "avx2", "avx512")
"""Values ``ATEN_CPU_CAPABILITY`` accepts (a CPU runs those it supports and the ones below)."""


def trials() -> list[Trial]:
    return [Trial("non_convex", n, 0.0, s, "faithful") for n in SIZES for s in SEEDS]


def committed(trial: Trial) -> dict[str, Any] | None:
    """The committed record of the quantity table's row for this trial (the file without the
    configuration hash, which the table sums)."""
    head, _, tail = trial.id.rpartition("-")
    base = head if re.fullmatch(r"c[0-9a-f]{12}", tail) else trial.id
    return load_record(HERE / "results" / "trials" / f"{base}.json")


def run_capability(capability: str, workers: int, quiet: bool) -> None:
    """Run every trial under ``capability`` in a child process (torch reads the variable
    once, when it loads)."""
    env = {**os.environ, "ATEN_CPU_CAPABILITY": capability, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, __file__, "--worker", capability, "--workers", str(workers)]
    if quiet:
        cmd.append("--quiet")
    subprocess.run(cmd, env=env, check=True)


def worker(capability: str, workers: int, quiet: bool) -> None:
    import torch

    got = torch.backends.cpu.get_cpu_capability()
    if got.lower() != capability.lower():
        raise SystemExit(f"ATEN_CPU_CAPABILITY={capability}: torch runs {got} (this CPU does "
                         f"not support {capability})")
    capture()
    run_sweep(trials(), OUT / capability.upper(), workers=workers, progress=not quiet)


def per_seed(row: dict[str, Any], capability: str, key: str) -> np.ndarray:
    """A row's per-seed values [12] of ``key`` under ``capability``, NaN where a trial is
    missing."""
    return np.array([np.nan if x is None else x
                     for x in row["capabilities"][capability][f"per_seed_{key}"]], dtype=float)


def summarise(capabilities: list[str]) -> dict[str, Any]:
    caps = [c.upper() for c in capabilities]
    rows: dict[str, Any] = {}
    for n in SIZES:
        ts = [t for t in trials() if t.data_size == n]
        per_cap = {c: [load_record(OUT / c / "trials" / f"{t.id}.json") for t in ts]
                   for c in caps}
        row: dict[str, Any] = {"capabilities": {}, "committed": None}
        for c, recs in per_cap.items():
            ok = [r for r in recs if r is not None]
            row["capabilities"][c] = {
                "e_distance": statistics(r["metrics"]["e_distance"] for r in ok),
                "iterations": statistics(r["train"]["iterations"] for r in ok),
                "per_seed_e_distance": [r["metrics"]["e_distance"] if r else None for r in recs],
                "per_seed_iterations": [r["train"]["iterations"] if r else None for r in recs]}
        old = [committed(t) for t in ts]
        row["committed"] = {"e_distance": statistics(r["metrics"]["e_distance"]
                                                     for r in old if r)}
        pairs = {}
        for i, a in enumerate(caps):
            for b in caps[i + 1:]:
                da, db = (per_seed(row, c, "e_distance") for c in (a, b))
                ia, ib = (per_seed(row, c, "iterations") for c in (a, b))
                same = int(np.sum(ia == ib))
                pairs[f"{a} vs {b}"] = {
                    "seeds_same_iterations": same,
                    "median_abs_iterations": float(np.nanmedian(np.abs(ia - ib))),
                    "max_abs_iterations": float(np.nanmax(np.abs(ia - ib))),
                    "median_rel_e_distance": float(np.nanmedian(np.abs(da - db)
                                                                / np.maximum(da, db))),
                    "max_rel_e_distance": float(np.nanmax(np.abs(da - db) / np.maximum(da, db))),
                    "max_e_distance_ratio": float(np.nanmax(np.maximum(da, db)
                                                            / np.minimum(da, db))),
                    "mean_shift_in_stds": float(abs(np.nanmean(da) - np.nanmean(db))
                                                / max(np.nanstd(da), np.nanstd(db)))}
        row["pairs"] = pairs
        rows[f"non_convex, {n} points"] = row
    return rows


def fmt(s: dict[str, float]) -> str:
    return "—" if s["n"] == 0 else f"{s['mean']:.3g} ± {s['std']:.3g} (n={s['n']})"


def write_report(rows: dict[str, Any], capabilities: list[str], command: str) -> None:
    caps = [c.upper() for c in capabilities]
    lines = ["# The 2D reproduction across torch CPU capabilities", "",
             f"Re-run: `{command}` (seeds 0-11, faithful variant, paper's stopping rule, one "
             "thread per trial). Each capability ran in its own process with "
             "`ATEN_CPU_CAPABILITY` set; provenance of each trial names the capability torch "
             "used and the CPU model.", "",
             "| row | " + " | ".join(f"{c}: e_distance" for c in caps)
             + " | committed table (as of 5cad74a) | " + " | ".join(f"{c}: iterations"
                                                                  for c in caps) + " |",
             "|---|" + "---|" * (2 * len(caps) + 1)]
    for name, row in rows.items():
        lines.append(f"| {name} | " + " | ".join(fmt(row["capabilities"][c]["e_distance"])
                                                 for c in caps)
                     + f" | {fmt(row['committed']['e_distance'])} | "
                     + " | ".join(fmt(row["capabilities"][c]["iterations"]) for c in caps)
                     + " |")
    lines += ["", "Per seed, between capabilities (same seed, same code, same machine):", "",
              "| row | pair | seeds stopping at the same iteration | iterations apart (median, "
              "max) | e_distance apart, relative to the larger (median, max) | largest e_distance "
              "ratio | row means apart, in row stds |",
              "|---|---|---|---|---|---|---|"]
    for name, row in rows.items():
        for pair, p in row["pairs"].items():
            lines.append(f"| {name} | {pair} | {p['seeds_same_iterations']} of {len(SEEDS)} | "
                         f"{p['median_abs_iterations']:.0f}, {p['max_abs_iterations']:.0f} | "
                         f"{p['median_rel_e_distance']:.0%}, {p['max_rel_e_distance']:.0%} | "
                         f"{p['max_e_distance_ratio']:.1f}x | {p['mean_shift_in_stds']:.2f} |")
    write_text(HERE / "results" / "cross_capability.md", "\n".join(lines) + "\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--capabilities", nargs="+", choices=CAPABILITIES,
                   default=["avx512", "avx2"])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--worker", choices=CAPABILITIES, default=None, help=argparse.SUPPRESS)
    p.add_argument("--report-only", action="store_true", help="tabulate; run nothing")
    args = p.parse_args()
    if args.worker:
        worker(args.worker, args.workers, args.quiet)
        return
    capture()
    if not args.report_only:
        for c in args.capabilities:
            run_capability(c, args.workers, args.quiet)
    rows = summarise(args.capabilities)
    command = ("OMP_NUM_THREADS=1 .venv/bin/python experiments/cross_capability.py "
               f"--capabilities {' '.join(args.capabilities)} --workers {args.workers}")
    write_json(HERE / "results" / "cross_capability.json",
               stamped({"rows": rows, "command": command}, vars(args) | {"worker": None}))
    write_report(rows, args.capabilities, command)
    print((HERE / "results" / "cross_capability.md").read_text())


if __name__ == "__main__":
    main()
