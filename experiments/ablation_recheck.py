"""Re-run ablation cells with the current trainer and compare them with the committed trials.

The committed ablation trials (``results/trials/NAME.json``, ids without a configuration hash)
were produced by the autograd training step, before the closed-form one. This script runs the
same trials (same seeds, goals, data) with today's code (ids ``NAME-cHASH``, so the sweep
resumes) and says, per cell, whether the new mean lies within the old spread.

Run (about 25 s per trial on one thread; 24 trials for the default cells):
    OMP_NUM_THREADS=1 .venv/bin/python experiments/ablation_recheck.py --workers 1
Writes results/trials/*-c*.json and results/ablation_recheck.{json,md}. Seeds 0..11.
"""

from __future__ import annotations

import argparse
from typing import Any

from ablation_common import RESULTS, SEEDS, write_summary, write_text

from cspace_geodesic.core.provenance import capture, provenance
from cspace_geodesic.evaluation.ablation import Trial, load_record, run_sweep, statistics

METRICS = ["e_distance", "e_gradient", "e_boundary"]


def compare(old: list[float], new: list[float]) -> dict[str, Any]:
    """Both cells' statistics and whether the new mean is within one old std of the old
    mean (and the old mean within one new std of the new one)."""
    so, sn = statistics(old), statistics(new)
    delta = abs(sn["mean"] - so["mean"])
    return {"old": so, "new": sn, "delta_mean": delta,
            "agree": bool(delta <= so["std"] and delta <= sn["std"])}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--domain", default="non_convex")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 10])
    p.add_argument("--seeds", type=int, nargs="+", default=SEEDS)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args()
    capture()
    trials = [Trial(args.domain, n, 0.0, s) for n in args.sizes for s in args.seeds]
    records = run_sweep(trials, RESULTS, workers=args.workers, progress=not args.quiet)
    cells: dict[str, Any] = {}
    lines = [f"# Ablation re-check: {args.domain}, current trainer against the committed trials",
             "", "Committed trials: `results/trials/NAME.json` (autograd training step); "
             "re-run: `results/trials/NAME-cHASH.json` (today's trainer, the same seeds). "
             "Agree: each mean within one (population) std of the other.", "",
             "Re-run: `OMP_NUM_THREADS=1 .venv/bin/python experiments/ablation_recheck.py "
             f"--workers 1` (seeds {args.seeds[0]}..{args.seeds[-1]})", "",
             "| data | metric | committed | re-run | Δ mean | agree |", "|---|---|---|---|---|---|"]
    per_seed: dict[str, Any] = {}
    for n in args.sizes:
        pairs = []
        for t, rec in zip(trials, records, strict=True):
            if t.data_size != n or rec.get("status") != "ok":
                continue
            old = load_record(RESULTS / "trials" / f"{t.name}.json")
            if old is not None:
                pairs.append((t.seed, old["metrics"], rec["metrics"]))
        per_seed[str(n)] = [{"seed": s, "old": o["e_distance"], "new": w["e_distance"]}
                            for s, o, w in pairs]
        for m in METRICS:
            c = compare([o[m] for _, o, _ in pairs], [w[m] for _, _, w in pairs])
            cells[f"{n}/{m}"] = c
            lines.append(f"| {n} | {m} | {c['old']['mean']:.3g} ± {c['old']['std']:.3g} | "
                         f"{c['new']['mean']:.3g} ± {c['new']['std']:.3g} | "
                         f"{c['delta_mean']:.3g} | {'yes' if c['agree'] else 'no'} |")
    lines += ["", f"Trials compared per cell: {len(args.seeds)} seeds.", ""]
    write_text(RESULTS / "ablation_recheck.md", "\n".join(lines))
    write_summary(RESULTS / "ablation_recheck.json", {
        "cells": cells, "per_seed_e_distance": per_seed,
        "provenance": provenance({"domain": args.domain, "sizes": args.sizes,
                                  "seeds": args.seeds})})
    print("\n".join(lines))


if __name__ == "__main__":
    main()
