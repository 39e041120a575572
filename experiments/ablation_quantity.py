"""Data-quantity ablation: 3 domains × dataset sizes [0, 1, 10, 100, 1000, ∞] × 12 trials.

Run (full, about an hour on 2 cores):   .venv/bin/python experiments/ablation_quantity.py
Improved variant (non-convex; placement changes nothing without data, so sizes 0 and ∞
are the faithful ones):                 .venv/bin/python experiments/ablation_quantity.py \
                                            --variant improved --domains non_convex \
                                            --sizes 1 10 100 1000
Writes experiments/results/trials/*.json (one per trial; re-running resumes),
quantity_<variant>.md / .json and quantity_<variant>.png. Seeds 0..11.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from ablation_common import (  # noqa: E402
    PAPER,
    SEEDS,
    cell,
    machine,
    metric_stats,
    paper_cell,
    run,
    smoke_trial,
    sweep_parser,
    write_summary,
    write_text,
)

from cspace_geodesic.core.atomic_io import write_atomic  # noqa: E402
from cspace_geodesic.evaluation.ablation import Trial, statistics  # noqa: E402

DOMAINS = ["convex", "non_convex", "non_simply_connected"]
SIZES: list[int | None] = [0, 1, 10, 100, 1000, None]
METRICS = ["e_distance", "e_gradient", "e_boundary"]


def size_key(size: int | None) -> str:
    return "inf" if size is None else str(size)


def main() -> None:
    p = sweep_parser(__doc__.splitlines()[0])
    p.add_argument("--domains", nargs="+", choices=DOMAINS, default=DOMAINS)
    p.add_argument("--sizes", nargs="+", default=[size_key(n) for n in SIZES],
                   choices=[size_key(n) for n in SIZES], help="dataset sizes to run")
    args = p.parse_args()
    sizes = [n for n in SIZES if size_key(n) in args.sizes]
    trials = [Trial(d, n, 0.0, s, args.variant) for d in args.domains for n in sizes
              for s in SEEDS]
    if args.smoke:
        trials = [smoke_trial(Trial("non_convex", 10, 0.0, s, args.variant)) for s in (0, 1)]
    records, out, seconds = run(args, trials)
    failed = [r for r in records if r["status"] != "ok"]
    domains = sorted({r["trial"]["domain"] for r in records}, key=DOMAINS.index)
    sizes = [n for n in SIZES if n in sizes]
    groups = {(d, size_key(n)): [r for r in records if r["trial"]["domain"] == d
                                 and r["trial"]["data_size"] == n] for d in domains
              for n in sizes}
    summary = {"variant": args.variant, "seeds": sorted({r["trial"]["seed"] for r in records}),
               "sweep_seconds_this_run": seconds, "machine": machine(),
               "failed": [r["id"] for r in failed], "cells": {}}
    lines = [f"# Data-quantity ablation ({args.variant})", "",
             "Maximum absolute errors over trials: mean ± std (population), (min, max). "
             "Each cell: ours above, the paper's below (— where the paper has no value).", ""]
    for d in domains:
        lines += [f"## {d}", "", "| data | " + " | ".join(METRICS) + " | iterations |",
                  "|---|" + "---|" * (len(METRICS) + 1)]
        for n in sizes:
            recs = [r for r in groups[(d, size_key(n))] if r["status"] == "ok"]
            stats = {m: metric_stats(recs, m) for m in METRICS}
            its = statistics(r["train"]["iterations"] for r in recs)
            summary["cells"][f"{d}/{size_key(n)}"] = {**stats, "iterations": its}
            paper = PAPER["quantity"].get(d, {}).get(size_key(n), {})
            row = [f"**ours** {cell(stats[m])}<br>*paper* {paper_cell(paper.get(m))}"
                   for m in METRICS]
            done = f"{its['mean']:.0f} ± {its['std']:.0f}" if its["n"] else "—"
            lines.append(f"| {size_key(n)} | " + " | ".join(row) +
                         f" | {done} ({its['n']} trials) |")
        lines.append("")
    lines += [f"Trials: {len(records) - len(failed)} ok, {len(failed)} failed. "
              f"Paper's iterations: {PAPER['quantity']['iterations'][0]} ± "
              f"{PAPER['quantity']['iterations'][1]}. Convex in the paper: "
              f"{PAPER['quantity']['convex_note']}.", ""]
    stem = f"quantity_{args.variant}"
    write_text(out / f"{stem}.md", "\n".join(lines))
    write_summary(out / f"{stem}.json", summary, vars(args))
    plot(groups, domains, sizes, out / f"{stem}.png", args.variant)
    print("\n".join(lines))
    print(f"sweep took {seconds:.0f} s this run; results in {out}")


def plot(groups, domains, sizes, path, variant) -> None:
    fig, axes = plt.subplots(1, len(domains), figsize=(5 * len(domains), 4), squeeze=False)
    rng = np.random.default_rng(0)
    for ax, d in zip(axes[0], domains, strict=True):
        for i, n in enumerate(sizes):
            vals = [r["metrics"]["e_distance"] for r in groups[(d, size_key(n))]
                    if r["status"] == "ok"]
            ax.scatter(i - 0.12 + rng.uniform(-0.06, 0.06, len(vals)), vals, s=14,
                       color="tab:blue", label="ours (trials)" if i == 0 else None)
            if vals:
                ax.boxplot([vals], positions=[i - 0.12], widths=0.2, showfliers=False)
            paper = PAPER["quantity"].get(d, {}).get(size_key(n))
            if paper:
                mean, std, lo, hi = paper["e_distance"]
                ax.errorbar([i + 0.15], [mean], yerr=[[mean - lo], [hi - mean]], fmt="o",
                            color="tab:red", capsize=3, label="paper (mean, min–max)"
                            if i == 0 else None)
        ax.set_xticks(range(len(sizes)), [size_key(n).replace("inf", "∞") for n in sizes])
        ax.set_yscale("log")
        ax.set_xlabel("dataset size")
        ax.set_ylabel("e_distance (max |d − d_gt|)")
        ax.set_title(d)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Data-quantity ablation, {variant}")
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)


if __name__ == "__main__":
    main()
