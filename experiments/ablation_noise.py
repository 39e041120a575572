"""Data-quality ablation: non-convex domain, sizes [1, 10], noise η in [0, 0.05, 0.10, 0.25],
12 datasets each; the same points (and the same noise draws, scaled by η) at every level.

Run (about 40 minutes on 2 cores; the η = 0 trials are shared with the quantity ablation):
    .venv/bin/python experiments/ablation_noise.py
Writes experiments/results/trials/*.json, noise_<variant>.md / .json / .png. Seeds 0..11.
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
from cspace_geodesic.evaluation.ablation import Trial  # noqa: E402

SIZES = [1, 10]
NOISES = [0.0, 0.05, 0.10, 0.25]


def consistency(records, sizes, noises) -> tuple[float, float]:
    """The paper's headline pair: (mean over datasets of the std across noise levels,
    mean over (size, η) cells of the std across datasets)."""
    e = {(r["trial"]["data_size"], r["trial"]["noise"], r["trial"]["seed"]):
         r["metrics"]["e_distance"] for r in records if r["status"] == "ok"}
    seeds = sorted({k[2] for k in e})
    across_noise = [np.std([e[(n, eta, s)] for eta in noises]) for n in sizes for s in seeds
                    if all((n, eta, s) in e for eta in noises)]
    across_data = [np.std([e[(n, eta, s)] for s in seeds if (n, eta, s) in e])
                   for n in sizes for eta in noises]
    return float(np.mean(across_noise)), float(np.mean(across_data))


def main() -> None:
    args = sweep_parser(__doc__.splitlines()[0]).parse_args()
    trials = [Trial("non_convex", n, eta, s, args.variant) for n in SIZES for eta in NOISES
              for s in SEEDS]
    if args.smoke:
        trials = [smoke_trial(Trial("non_convex", 1, eta, 0, args.variant)) for eta in (0, 0.25)]
    records, out, seconds = run(args, trials)
    sizes = [n for n in SIZES if any(r["trial"]["data_size"] == n for r in records)]
    noises = [eta for eta in NOISES if any(r["trial"]["noise"] == eta for r in records)]
    summary = {"variant": args.variant, "sweep_seconds_this_run": seconds, "machine": machine(),
               "failed": [r["id"] for r in records if r["status"] != "ok"], "cells": {}}
    lines = [f"# Data-quality ablation ({args.variant}), non-convex domain", "",
             "e_distance over datasets: mean ± std (population), (min, max); ours above, the "
             "paper's below.", "", "| noise η | " + " | ".join(f"{n} points" for n in sizes) +
             " |", "|---|" + "---|" * len(sizes)]
    for eta in noises:
        row = []
        for n in sizes:
            recs = [r for r in records if r["trial"]["data_size"] == n
                    and r["trial"]["noise"] == eta and r["status"] == "ok"]
            stats = metric_stats(recs, "e_distance")
            summary["cells"][f"{n}/{eta:g}"] = stats
            paper = PAPER["noise"].get(str(n), {}).get(f"{eta:g}")
            row.append(f"**ours** {cell(stats)}<br>*paper* {paper_cell(paper)}")
        lines.append(f"| {eta:g} | " + " | ".join(row) + " |")
    across_noise, across_data = consistency(records, sizes, noises)
    paper_noise = PAPER["noise"]["std_across_noise_levels"]
    paper_data = PAPER["noise"]["std_across_datasets"]
    summary["std_across_noise_levels"], summary["std_across_datasets"] = across_noise, across_data
    lines += ["", "Mean over datasets of the std of e_distance across noise levels, against the "
              "mean over cells of the std across datasets:", "",
              "| | across noise levels | across datasets | ratio |", "|---|---|---|---|",
              f"| ours | {across_noise:.3f} | {across_data:.3f} | "
              f"{across_data / across_noise:.1f}× |",
              f"| paper | {paper_noise} | {paper_data} | {paper_data / paper_noise:.1f}× |", ""]
    stem = f"noise_{args.variant}"
    write_text(out / f"{stem}.md", "\n".join(lines))
    write_summary(out / f"{stem}.json", summary, vars(args))
    plot(records, sizes, noises, out / f"{stem}.png")
    print("\n".join(lines))
    print(f"sweep took {seconds:.0f} s this run; results in {out}")


def plot(records, sizes, noises, path) -> None:
    fig, axes = plt.subplots(1, len(sizes), figsize=(5 * len(sizes), 4), squeeze=False)
    for ax, n in zip(axes[0], sizes, strict=True):
        seeds = sorted({r["trial"]["seed"] for r in records})
        for s in seeds:
            vals = [next((r["metrics"]["e_distance"] for r in records if r["status"] == "ok"
                          and r["trial"]["data_size"] == n and r["trial"]["noise"] == eta
                          and r["trial"]["seed"] == s), np.nan) for eta in noises]
            ax.plot(noises, vals, "o-", alpha=0.6, linewidth=1)
        ax.set_yscale("log")
        ax.set_xlabel("noise level η")
        ax.set_ylabel("e_distance")
        ax.set_title(f"{n} data points: one line per dataset (seed)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)


if __name__ == "__main__":
    main()
